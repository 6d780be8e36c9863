#pragma once
// What the HTTP handlers call: validate a scene document (mapping SceneError to the API's statuses),
// enqueue it, probe its cost. Transport-free so that tests and the fuzzer drive it without sockets.
#include <cstddef>
#include <mutex>
#include <optional>
#include <string>
#include <string_view>

#include "renderer/scene/SceneParser.h"
#include "server/jobs/JobQueue.h"

namespace lucent::server {

struct ServiceLimits {
  std::size_t max_body = 8u << 20;  // bytes of one request body (also the scene byte limit)
  ParseLimits parse;                // resolution, spp, triangles, JSON depth
};

class JobService {
public:
  JobService(JobQueue& queue, std::filesystem::path assets, ServiceLimits limits);

  // Parses and validates; throws ApiError 400 (malformed / too deep), 413 (limits), 422 (invalid).
  SceneDesc validateScene(std::string_view body, bool loadAssets) const;
  // Validates, then enqueues durably. Throws ApiError (above, and 503 + Retry-After when the queue is full).
  JobRecord submit(std::string_view body, std::optional<int> priority);
  // POST /v1/validate: the cost probe as JSON text. One probe at a time (503 otherwise): it renders.
  std::string probe(std::string_view body);

  JobQueue& queue() { return queue_; }
  const ServiceLimits& limits() const { return limits_; }
  const ParseOptions& parseOptions() const { return parse_; }

private:
  JobQueue& queue_;
  ServiceLimits limits_;
  ParseOptions parse_;
  std::mutex probeMutex_;
};

}  // namespace lucent::server
