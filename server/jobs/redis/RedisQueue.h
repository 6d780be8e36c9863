#pragma once
// JobQueue over Redis (issue 9, `--queue redis://HOST:PORT`). The API side (submit, get, list, cancel,
// counts, latest image, event subscriptions) works from any number of API processes; the data layout
// and every atomic step live in RedisPassScheduler.
//
// Workers: the scale-out path is RedisPassWorker, which splits every job into sample ranges rendered by
// any worker. The JobQueue worker methods (claim / publishProgress / release / finish) are implemented
// too, for a whole-job worker such as WorkerPool: claim() takes a queued job exclusively (its ranges
// are withdrawn), publishProgress() doubles as the claim's heartbeat, and a job whose exclusive worker
// stops heartbeating for a visibility timeout is queued again (failed after max_deliveries claims).
// Do not mix both kinds of workers on one Redis: a job started by one kind is not joined by the other.
//
// Redis unreachable (or loading, or read-only): every method throws QueueUnavailable, after at most
// the connect/command timeouts, so the API answers 503.
#include <atomic>
#include <memory>
#include <mutex>
#include <thread>

#include "server/jobs/JobQueue.h"
#include "server/jobs/redis/RedisPassScheduler.h"

namespace lucent::server {

class RedisQueue final : public JobQueue {
public:
  explicit RedisQueue(RedisQueueOptions options);
  ~RedisQueue() override;

  JobRecord submit(const std::string& scene, int priority, const std::string& mode,
                   const std::string& initial_report) override;
  std::optional<JobRecord> get(const std::string& id) override;
  std::vector<JobRecord> list(std::size_t limit, const std::string& before = {}) override;
  std::optional<JobRecord> cancel(const std::string& id) override;
  std::size_t queuedCount() override;
  std::map<JobState, std::size_t> countByState() override;

  std::optional<JobRecord> claim(const std::string& worker, std::chrono::milliseconds timeout) override;
  void onCancelRequested(std::function<void(const std::string& id)> handler) override;
  void publishProgress(const std::string& id, const std::string& report, const std::string& convergence,
                       std::shared_ptr<const Image> image, std::uint64_t image_spp) override;
  void release(const std::string& id) override;
  void retryLater(const std::string& id, const std::string& code, const std::string& error) override;
  void finish(const std::string& id, JobState state, const std::string& error, const std::string& report,
              const std::string& convergence, const std::string& error_code = std::string()) override;

  std::optional<LiveImage> latestImage(const std::string& id) override;
  std::optional<std::uint64_t> latestImageSpp(const std::string& id) override;
  std::optional<LiveImage> latestDenoisedImage(const std::string& id) override;
  std::optional<std::uint64_t> latestDenoisedImageSpp(const std::string& id) override;
  void publishDenoised(const std::string& id, std::shared_ptr<const Image> image, std::uint64_t spp) override;
  std::unique_ptr<Subscription> subscribe(const std::string& id,
                                          std::function<void(const JobEvent&)> callback) override;
  void shutdown() override;
  std::vector<std::string> remoteStorageFailures() override;

  // True if Redis answers PING now (health checks).
  bool reachable();
  const RedisQueueOptions& options() const { return sched_.options(); }
  RedisPassScheduler& scheduler() { return sched_; }

private:
  template <class F>
  auto withClient(F&& f) -> decltype(f(std::declval<redis::RedisClient&>()));
  void requeueExpired(redis::RedisClient& c);

  RedisPassScheduler sched_;
  redis::RedisPool pool_;
  std::atomic<bool> shutdown_{false};
  std::mutex cancel_mutex_;
  std::function<void(const std::string&)> cancel_handler_;
  std::thread cancel_thread_;
  std::atomic<long long> next_requeue_ms_{0};
  std::string consumer_prefix_;
};

std::unique_ptr<JobQueue> makeRedisQueue(const RedisQueueOptions& options);

}  // namespace lucent::server
