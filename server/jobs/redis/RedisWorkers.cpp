#include "server/jobs/redis/RedisWorkers.h"

#include "server/jobs/redis/RedisPassWorker.h"

namespace lucent::server {

namespace {

long long positive(const std::string& name, const std::string& value, long long max) {
  std::size_t used = 0;
  long long v = 0;
  try {
    v = std::stoll(value, &used);
  } catch (const std::exception&) {
    used = 0;
  }
  if (used != value.size() || v < 1 || v > max)
    throw std::invalid_argument("queue URL parameter " + name + "=" + value + " must be an integer in [1, " +
                                std::to_string(max) + "]");
  return v;
}

}  // namespace

RedisQueueOptions redisQueueOptions(const std::string& url, std::size_t max_queued) {
  RedisQueueOptions o;
  const auto q = url.find('?');
  o.client.endpoint = redis::Endpoint::parse(url.substr(0, q));
  o.max_queued = max_queued;
  if (q == std::string::npos) return o;
  // Tuning knobs as URL parameters, so a deployment sets them where it names the queue:
  // redis://HOST:PORT?visibility_ms=30000&max_deliveries=3&ranges=32&min_range_spp=16&prefix=lucent:
  std::string rest = url.substr(q + 1);
  while (!rest.empty()) {
    const auto amp = rest.find('&');
    const std::string kv = rest.substr(0, amp);
    rest = amp == std::string::npos ? "" : rest.substr(amp + 1);
    const auto eq = kv.find('=');
    if (eq == std::string::npos) throw std::invalid_argument("queue URL parameter '" + kv + "' has no value");
    const std::string k = kv.substr(0, eq), v = kv.substr(eq + 1);
    if (k == "visibility_ms") o.visibility_timeout = std::chrono::milliseconds(positive(k, v, 86400000));
    else if (k == "max_deliveries") o.max_deliveries = int(positive(k, v, 1000));
    else if (k == "ranges") o.ranges_per_job = int(positive(k, v, 4096));
    else if (k == "min_range_spp") o.min_range_spp = int(positive(k, v, 1 << 20));
    else if (k == "tile") o.tile_px = int(positive(k, v, 1 << 16));
    else if (k == "spool") o.spool = v;
    else if (k == "prefix") {
      if (v.empty() || v.size() > 64 || v.find_first_of(" \t\r\n") != std::string::npos)
        throw std::invalid_argument("queue URL parameter prefix must be 1-64 characters without spaces");
      o.prefix = v;
    } else {
      throw std::invalid_argument("unknown queue URL parameter '" + k +
                                  "' (valid: visibility_ms, max_deliveries, ranges, min_range_spp, tile, spool, prefix)");
    }
  }
  return o;
}

RedisWorkers::RedisWorkers(const RedisQueueOptions& options, int count, int threads, const ParseOptions& parse,
                           Logger& log, std::shared_ptr<BlobCache> blobs, StorageHealth* storage) {
  const RangeRendererFactory factory = sessionRendererFactory(parse, threads, std::move(blobs));
  for (int i = 0; i < count; ++i) {
    PassWorkerOptions w;
    w.factory = factory;
    w.storage = storage;
    workers_.push_back(std::make_unique<RedisPassWorker>(options, w, &log));
  }
  for (auto& w : workers_) w->start();
}

RedisWorkers::~RedisWorkers() { stop(); }

void RedisWorkers::stop() {
  for (auto& w : workers_) w->stop();
  for (auto& w : workers_) w->join();
}

}  // namespace lucent::server
