#include "server/jobs/redis/RedisQueue.h"

#include <unistd.h>

#include <condition_variable>
#include <random>

namespace lucent::server {

using redis::Args;
using redis::RedisClient;
using redis::RedisError;
using redis::RedisUnavailable;
using redis::Reply;

namespace {

// Whole-job claim: ARGV 3 id, 4 worker. The job's ranges are withdrawn (one worker renders it all).
const std::string kExclusive = RedisPassScheduler::luaScript(R"LUA(
local id = ARGV[3]
local k = jk(id)
local st = redis.call('HGET', k, 'state')
if st ~= 'queued' then return st or 'gone' end
local t = string.format('%.6f', now())
redis.call('HSET', k, 'state', 'running', 'started', t, 'exclusive', ARGV[4], 'lease', t)
redis.call('HINCRBY', k, 'attempts', 1)
redis.call('ZREM', P .. 'queued', id)
redis.call('ZADD', P .. 'running', redis.call('HGET', k, 'seq'), id)
cleanup(id)
return 'ok'
)LUA");

// Back to queued: ARGV 3 id, 4 '1' = the worker was lost (counts as an attempt; failed past the
// limit), '0' = a graceful release (the claim is not counted), 5 max attempts, 6 visibility seconds
// (lost only: the lease must be older than this).
const std::string kRequeue = RedisPassScheduler::luaScript(R"LUA(
local id = ARGV[3]
local k = jk(id)
local h = redis.call('HMGET', k, 'state', 'exclusive', 'lease', 'attempts', 'cancel')
if h[1] ~= 'running' or not h[2] or h[2] == '' then return 0 end
if ARGV[4] == '1' then
  if now() - tonumber(h[3] or '0') < tonumber(ARGV[6]) then return 0 end
  if h[5] == '1' then
    terminal(id, 'cancelled', 'cancelled by request')
    return 1
  end
  if tonumber(h[4] or '0') >= tonumber(ARGV[5]) then
    redis.call('HSET', k, 'error_code', 'attempts_exhausted')
    terminal(id, 'failed', 'its worker was lost ' .. h[4] .. ' times (crashed or hung); it is not retried')
    return 1
  end
else
  redis.call('HINCRBY', k, 'attempts', -1)
end
redis.call('HSET', k, 'state', 'queued', 'exclusive', '', 'issued', '0', 'merged', '0')
redis.call('DEL', k .. ':done')
redis.call('ZREM', P .. 'running', id)
redis.call('ZADD', P .. 'queued', redis.call('HGET', k, 'seq'), id)
issue(id)
return 1
)LUA");

// ARGV 3 id, 4 state, 5 error, 6 report, 7 convergence
const std::string kFinish = RedisPassScheduler::luaScript(R"LUA(
local id = ARGV[3]
local k = jk(id)
local st = redis.call('HGET', k, 'state')
if st ~= 'running' and st ~= 'queued' then return 0 end
redis.call('HSET', k, 'report', ARGV[6], 'convergence', ARGV[7], 'error_code', ARGV[8])
if ARGV[4] == 'done' then
  redis.call('HINCRBY', k, 'completions', 1)
  redis.call('INCR', P .. 'completions')
end
terminal(id, ARGV[4], ARGV[5])
return 1
)LUA");

// A whole-job worker's job given back after a storage failure: ARGV 3 id, 4 code, 5 error, 6 event data.
// Queued again like a graceful release (the claim not counted), with the coded error and retries + 1.
const std::string kRetryLater = RedisPassScheduler::luaScript(R"LUA(
local id = ARGV[3]
local k = jk(id)
local h = redis.call('HMGET', k, 'state', 'exclusive')
if h[1] ~= 'running' or not h[2] or h[2] == '' then return 0 end
redis.call('HINCRBY', k, 'attempts', -1)
redis.call('HINCRBY', k, 'retries', 1)
redis.call('HSET', k, 'state', 'queued', 'exclusive', '', 'issued', '0', 'merged', '0', 'error', ARGV[5],
  'error_code', ARGV[4])
redis.call('DEL', k .. ':done')
redis.call('ZREM', P .. 'running', id)
redis.call('ZADD', P .. 'queued', redis.call('HGET', k, 'seq'), id)
issue(id)
event(id, 'progress', ARGV[6])
return 1
)LUA");

// ARGV 3 id, 4 report, 5 convergence, 6 image bytes ('' = none), 7 image spp, 8 image event data
const std::string kProgress = RedisPassScheduler::luaScript(R"LUA(
local id = ARGV[3]
local k = jk(id)
if redis.call('HGET', k, 'state') ~= 'running' then return 0 end
redis.call('HSET', k, 'report', ARGV[4], 'convergence', ARGV[5], 'lease', string.format('%.6f', now()))
event(id, 'progress', ARGV[4])
if ARGV[6] ~= '' then
  redis.call('SET', k .. ':img', ARGV[6])
  redis.call('HSET', k, 'img_spp', ARGV[7])
  event(id, 'image', ARGV[8])
end
return 1
)LUA");

bool transientError(const RedisError& e) {
  const std::string_view w = e.what();
  for (const char* code : {"LOADING", "BUSY", "MASTERDOWN", "READONLY", "OOM", "TRYAGAIN", "CLUSTERDOWN"})
    if (w.find(code) != std::string_view::npos) return true;
  return false;
}

// One subscription: its own thread and connection reading the job's event stream from the position it
// had at subscription time (no history), delivering events in stream order.
class RedisSubscription final : public Subscription {
public:
  RedisSubscription(const RedisPassScheduler& sched, std::string id, std::string start,
                    std::function<void(const JobEvent&)> cb)
      : key_(sched.eventsKey(id)), id_(std::move(id)), last_(std::move(start)), cb_(std::move(cb)),
        block_(std::min<std::chrono::milliseconds>(sched.options().block, std::chrono::milliseconds(500))),
        client_(sched.options().client), thread_([this] { run(); }) {}
  ~RedisSubscription() override {
    stop_ = true;
    if (thread_.joinable()) thread_.join();  // after this the callback is never called again
  }

private:
  void run() {
    while (!stop_) {
      try {
        const Reply r = client_.blockingCommand(
            {"XREAD", "COUNT", "100", "BLOCK", std::to_string(block_.count()), "STREAMS", key_, last_}, block_);
        if (r.isNil() || r.size() == 0) continue;
        for (const auto& e : r[0][1].asArray()) {
          last_ = e[0].asString();
          const auto f = e[1].asMap();
          const auto t = f.find("type");
          const auto d = f.find("data");
          if (t == f.end() || stop_) continue;
          cb_(JobEvent{id_, t->second, d == f.end() ? "{}" : d->second});
        }
      } catch (const std::exception&) {
        // Redis gone: wait (backing off) and resume from the last id seen, so nothing is skipped.
        client_.waitConnected(std::chrono::steady_clock::now() + std::chrono::milliseconds(200));
      }
    }
  }

  std::string key_, id_, last_;
  std::function<void(const JobEvent&)> cb_;
  std::chrono::milliseconds block_;
  RedisClient client_;
  std::atomic<bool> stop_{false};
  std::thread thread_;
};

}  // namespace

RedisQueue::RedisQueue(RedisQueueOptions options)
    : sched_(std::move(options)), pool_(sched_.options().client, sched_.options().pool_size) {
  char host[256] = {0};
  if (gethostname(host, sizeof host - 1) != 0) std::snprintf(host, sizeof host, "host");
  consumer_prefix_ = std::string(host) + "-" + std::to_string(getpid()) + "-";
  // Create the streams and groups if Redis is up; otherwise the first worker claim does it.
  try {
    auto c = pool_.lease();
    sched_.ensureGroups(*c);
  } catch (const RedisUnavailable&) {
  }
}

RedisQueue::~RedisQueue() {
  shutdown();
  if (cancel_thread_.joinable()) cancel_thread_.join();
}

template <class F>
auto RedisQueue::withClient(F&& f) -> decltype(f(std::declval<RedisClient&>())) {
  try {
    auto c = pool_.lease();
    return f(*c);
  } catch (const RedisUnavailable&) {
    // Clients see 503 with this text: no Redis address or internals in it.
    throw QueueUnavailable("the job queue is unavailable (Redis unreachable); retry later");
  } catch (const RedisError& e) {
    if (transientError(e))
      throw QueueUnavailable("the job queue is unavailable (Redis is loading or read-only); retry later");
    throw;
  }
}

bool RedisQueue::reachable() {
  try {
    auto c = pool_.lease();
    return c->command({"PING"}).isString();
  } catch (const std::exception&) {
    return false;
  }
}

JobRecord RedisQueue::submit(const std::string& scene, int priority, const std::string& mode,
                             const std::string& initial_report) {
  return withClient([&](RedisClient& c) { return sched_.submit(c, scene, priority, mode, initial_report); });
}

std::optional<JobRecord> RedisQueue::get(const std::string& id) {
  return withClient([&](RedisClient& c) { return sched_.get(c, id, true); });
}

std::vector<JobRecord> RedisQueue::list(std::size_t limit, const std::string& before) {
  return withClient([&](RedisClient& c) { return sched_.list(c, limit, before); });
}

std::optional<JobRecord> RedisQueue::cancel(const std::string& id) {
  return withClient([&](RedisClient& c) { return sched_.cancel(c, id); });
}

std::size_t RedisQueue::queuedCount() {
  return withClient([&](RedisClient& c) { return sched_.queuedCount(c); });
}

std::map<JobState, std::size_t> RedisQueue::countByState() {
  return withClient([&](RedisClient& c) { return sched_.countByState(c); });
}

std::optional<LiveImage> RedisQueue::latestImage(const std::string& id) {
  return withClient([&](RedisClient& c) { return sched_.latestImage(c, id); });
}

std::optional<std::uint64_t> RedisQueue::latestImageSpp(const std::string& id) {
  return withClient([&](RedisClient& c) { return sched_.latestImageSpp(c, id); });
}

std::optional<LiveImage> RedisQueue::latestDenoisedImage(const std::string& id) {
  return withClient([&](RedisClient& c) { return sched_.latestDenoisedImage(c, id); });
}

std::optional<std::uint64_t> RedisQueue::latestDenoisedImageSpp(const std::string& id) {
  return withClient([&](RedisClient& c) { return sched_.latestDenoisedImageSpp(c, id); });
}

void RedisQueue::publishDenoised(const std::string& id, std::shared_ptr<const Image> image, std::uint64_t spp) {
  if (!image) return;
  withClient([&](RedisClient& c) {
    sched_.publishDenoised(c, id, *image, spp);
    return 0;
  });
}

void RedisQueue::requeueExpired(RedisClient& c) {
  const long long now = std::chrono::duration_cast<std::chrono::milliseconds>(
                            std::chrono::steady_clock::now().time_since_epoch())
                            .count();
  if (now < next_requeue_ms_) return;
  next_requeue_ms_ = now + std::max<long long>(100, sched_.options().visibility_timeout.count() / 2);
  const Reply running = c.command({"ZRANGE", sched_.options().prefix + "running", "0", "-1"});
  const double vis = double(sched_.options().visibility_timeout.count()) / 1000.0;
  for (const auto& id : running.asArray())
    c.eval(kRequeue, {},
           {sched_.options().prefix, sched_.evmax(), id.asString(), "1", std::to_string(sched_.options().max_deliveries),
            std::to_string(vis)});
}

std::optional<JobRecord> RedisQueue::claim(const std::string& worker, std::chrono::milliseconds timeout) {
  const auto deadline = std::chrono::steady_clock::now() + timeout;
  const std::string consumer = consumer_prefix_ + worker;
  while (!shutdown_) {
    const auto left = std::chrono::duration_cast<std::chrono::milliseconds>(deadline - std::chrono::steady_clock::now());
    if (left.count() <= 0) return std::nullopt;
    auto rec = withClient([&](RedisClient& c) -> std::optional<JobRecord> {
      requeueExpired(c);
      auto task = sched_.claim(c, consumer, std::min(left, sched_.options().block));
      if (!task) return std::nullopt;
      const std::string r =
          c.eval(kExclusive, {}, {sched_.options().prefix, sched_.evmax(), task->job, consumer}).asString();
      if (r == "ok") return sched_.get(c, task->job, true);
      if (r == "running") sched_.release(c, *task, "");  // a split job: leave it to the range workers
      else sched_.drop(c, *task);
      return std::nullopt;
    });
    if (rec) return rec;
  }
  return std::nullopt;
}

void RedisQueue::onCancelRequested(std::function<void(const std::string& id)> handler) {
  {
    std::lock_guard lock(cancel_mutex_);
    cancel_handler_ = std::move(handler);
  }
  if (cancel_thread_.joinable()) return;
  cancel_thread_ = std::thread([this] {
    RedisClient c(sched_.options().client);
    std::string last = "$";
    const auto block = std::min<std::chrono::milliseconds>(sched_.options().block, std::chrono::milliseconds(500));
    while (!shutdown_) {
      try {
        const Reply r = c.blockingCommand(
            {"XREAD", "COUNT", "100", "BLOCK", std::to_string(block.count()), "STREAMS", sched_.cancelsKey(), last},
            block);
        if (r.isNil() || r.size() == 0) {
          if (last == "$") {
            // Pin the position so a cancel that lands between two reads is not skipped.
            const Reply tail = c.command({"XREVRANGE", sched_.cancelsKey(), "+", "-", "COUNT", "1"});
            last = tail.size() > 0 ? tail[0][0].asString() : "0-0";
          }
          continue;
        }
        for (const auto& e : r[0][1].asArray()) {
          last = e[0].asString();
          const auto f = e[1].asMap();
          const auto it = f.find("job");
          if (it == f.end()) continue;
          std::function<void(const std::string&)> h;
          {
            std::lock_guard lock(cancel_mutex_);
            h = cancel_handler_;
          }
          if (h) h(it->second);
        }
      } catch (const std::exception&) {
        c.waitConnected(std::chrono::steady_clock::now() + std::chrono::milliseconds(200));
      }
    }
  });
}

void RedisQueue::publishProgress(const std::string& id, const std::string& report, const std::string& convergence,
                                 std::shared_ptr<const Image> image, std::uint64_t image_spp) {
  const std::string bytes = image ? RedisPassScheduler::encodeLiveImage(*image) : std::string();
  const std::string img = "{\"spp\":" + std::to_string(image_spp) + ",\"url\":\"/v1/jobs/" + id +
                          "/image?format=png&spp=" + std::to_string(image_spp) + "\"}";
  withClient([&](RedisClient& c) {
    c.eval(kProgress, {},
           {sched_.options().prefix, sched_.evmax(), id, report, convergence, bytes, std::to_string(image_spp), img});
    return 0;
  });
}

void RedisQueue::release(const std::string& id) {
  withClient([&](RedisClient& c) {
    c.eval(kRequeue, {}, {sched_.options().prefix, sched_.evmax(), id, "0", "0", "0"});
    return 0;
  });
}

void RedisQueue::retryLater(const std::string& id, const std::string& code, const std::string& error) {
  std::string data = "{\"state\":\"queued\",\"error_code\":\"" + code + "\",\"error\":\"";
  for (const unsigned char ch : error) {
    if (ch == '"' || ch == '\\') data += '\\';
    data += ch < 0x20 ? ' ' : char(ch);
  }
  data += "\"}";
  withClient([&](RedisClient& c) {
    c.eval(kRetryLater, {}, {sched_.options().prefix, sched_.evmax(), id, code, error, data});
    return 0;
  });
}

void RedisQueue::finish(const std::string& id, JobState state, const std::string& error, const std::string& report,
                        const std::string& convergence, const std::string& error_code) {
  withClient([&](RedisClient& c) {
    c.eval(kFinish, {},
           {sched_.options().prefix, sched_.evmax(), id, std::string(stateName(state)), error, report, convergence,
            error_code});
    return 0;
  });
}

std::unique_ptr<Subscription> RedisQueue::subscribe(const std::string& id,
                                                    std::function<void(const JobEvent&)> callback) {
  // Start after the newest event that exists now: the subscriber gets no history, and nothing
  // published after this call is missed (even before the subscription thread's first read).
  const std::string start = withClient([&](RedisClient& c) {
    const Reply tail = c.command({"XREVRANGE", sched_.eventsKey(id), "+", "-", "COUNT", "1"});
    return tail.size() > 0 ? tail[0][0].asString() : std::string("0-0");
  });
  return std::make_unique<RedisSubscription>(sched_, id, start, std::move(callback));
}

void RedisQueue::shutdown() { shutdown_ = true; }

std::vector<std::string> RedisQueue::remoteStorageFailures() {
  std::vector<std::string> out;
  const auto reports = withClient([&](RedisClient& c) { return c.command({"HGETALL", sched_.options().prefix + "storage"}).asMap(); });
  const double now = unixNow();
  for (const auto& [worker, line] : reports) {
    // "<unix seconds> <area> <code> <message>", stamped at every failed try of a failing worker.
    const double at = std::strtod(line.c_str(), nullptr);
    const std::size_t space = line.find(' ');
    if (now - at > 120 || space == std::string::npos) continue;
    out.push_back(worker + " " + line.substr(space + 1));
  }
  return out;
}

std::unique_ptr<JobQueue> makeRedisQueue(const RedisQueueOptions& options) {
  return std::make_unique<RedisQueue>(options);
}

}  // namespace lucent::server
