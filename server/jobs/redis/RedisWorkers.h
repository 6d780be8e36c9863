#pragma once
// What lucentd needs to run on the Redis queue: the options from `--queue redis://HOST:PORT` and the
// process's pass workers (`--role worker|all`), so that main.cpp only wires flags.
#include <memory>
#include <string>
#include <vector>

#include "renderer/scene/SceneParser.h"
#include "server/api/Api.h"
#include "server/jobs/redis/RedisPassScheduler.h"

namespace lucent::server {

class BlobCache;
class RedisPassWorker;
class StorageHealth;

// Throws std::invalid_argument with the reason for a malformed URL.
RedisQueueOptions redisQueueOptions(const std::string& url, std::size_t max_queued);

// `count` RedisPassWorker threads, each rendering with `threads` render threads. Destruction (or stop())
// stops them; a range being rendered is given back for another worker.
class RedisWorkers {
public:
  // `blobs`: the cache a worker process without the API's blob store fetches jobs' blobs into.
  // `storage`: the spool's health (failed tile-film writes reported, its gate obeyed).
  RedisWorkers(const RedisQueueOptions& options, int count, int threads, const ParseOptions& parse, Logger& log,
               std::shared_ptr<BlobCache> blobs = nullptr, StorageHealth* storage = nullptr);
  ~RedisWorkers();
  void stop();

private:
  std::vector<std::unique_ptr<RedisPassWorker>> workers_;
};

}  // namespace lucent::server
