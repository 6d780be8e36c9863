#pragma once
// What the HTTP handlers call: validate a scene document (mapping SceneError to the API's statuses),
// enqueue it, probe its cost. Transport-free so that tests and the fuzzer drive it without sockets.
#include <cstddef>
#include <mutex>
#include <optional>
#include <shared_mutex>
#include <string>
#include <string_view>

#include "renderer/scene/SceneParser.h"
#include "server/assets/BlobStore.h"
#include "server/jobs/GlbScene.h"
#include "server/jobs/JobQueue.h"

namespace lucent::server {

struct ServiceLimits {
  std::size_t max_body = 8u << 20;  // bytes of one request body (also the scene byte limit)
  ParseLimits parse;                // resolution, spp, triangles, JSON depth
};

class JobService {
public:
  // `blobs`: the blob store scenes with an "assets" manifest resolve their files in (nullptr: none, a
  // manifest is then an error at /assets).
  JobService(JobQueue& queue, std::filesystem::path assets, ServiceLimits limits, BlobStore* blobs = nullptr);

  // Parses and validates; throws ApiError 400 (malformed / too deep), 413 (limits), 422 (invalid).
  SceneDesc validateScene(std::string_view body, bool loadAssets) const;
  // Validates, then enqueues durably. Throws ApiError (above, and 503 + Retry-After when the queue is full).
  JobRecord submit(std::string_view body, std::optional<int> priority);
  // The one-request GLB job of the stored blob `digest` (GlbScene.h): the scene is made from the file
  // (a first parse tells its camera, bounds and lights), validated and enqueued like any other. Throws
  // ApiError as submit() does; 422 at "" for bytes that are not a GLB.
  JobRecord submitGlb(const std::string& digest, const GlbJobSettings& settings, std::optional<int> priority);
  // POST /v1/validate: the cost probe as JSON text. One probe at a time (503 otherwise): it renders.
  std::string probe(std::string_view body);

  // Held by the blob store's garbage collection while it decides what no job references: a submission
  // holds the shared side from the parse that finds its blobs to the enqueue that makes them referenced,
  // so no sweep can fall between the two.
  std::unique_lock<std::shared_mutex> pauseSubmissions() { return std::unique_lock(submitMutex_); }

  JobQueue& queue() { return queue_; }
  BlobStore* blobs() { return blobs_; }
  const ServiceLimits& limits() const { return limits_; }
  const ParseOptions& parseOptions() const { return parse_; }

private:
  JobRecord enqueue(std::string_view body, const SceneDesc& desc, std::optional<int> priority);

  JobQueue& queue_;
  ServiceLimits limits_;
  BlobStore* blobs_;
  ParseOptions parse_;
  std::mutex probeMutex_;
  std::shared_mutex submitMutex_;
};

}  // namespace lucent::server
