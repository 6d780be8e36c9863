#pragma once
// A fixed pool of render workers: each claims a job from the queue, renders it pass by pass through the
// renderer facade, publishes throttled progress and partial images, saves a resumable film checkpoint
// every few seconds and finishes the job with its images on disk. No exception escapes a worker thread:
// a job that throws ends `failed` with the message.
//
// Storage (docs/api.md, "Storage failures"): a job is `done` only once its PNG and EXR are stored. When
// the disk refuses them the job goes back to the queue with the coded error (JobQueue::retryLater), its
// last checkpoint kept, and the workers start no new job but StorageHealth's trials until a write works
// again. A checkpoint the disk refuses only costs a restart from an older one: the job goes on.
#include <chrono>
#include <memory>
#include <mutex>
#include <set>
#include <string>
#include <thread>
#include <unordered_map>
#include <vector>

#include "renderer/core/StopToken.h"
#include "renderer/scene/SceneParser.h"
#include "server/api/Api.h"
#include "server/jobs/JobQueue.h"
#include "server/jobs/Metrics.h"
#include "server/jobs/ResultStore.h"
#include "server/jobs/StorageHealth.h"

namespace lucent::server {

struct WorkerOptions {
  int workers = 1;
  int threads_per_job = 0;  // 0 = all cores
  ParseOptions parse;       // base_dir = --assets, server limits
  std::chrono::milliseconds publish_interval{250};     // at most one partial image per interval
  std::chrono::milliseconds checkpoint_interval{2000};  // film saved at most this often
  // Big films: a checkpoint or a partial image is taken no sooner than `overhead_factor` times its own
  // last cost after the previous one (100: each costs at most ~1 % of the render), and the partial image is
  // a box-filtered preview of at most `preview_pixels` (the final image is always full size). (50 was
  // measured at +6.6 % CPU against `lucent render` at 3840x2160 16 spp: the PNG each announced partial
  // image costs its viewers comes on top; tests/bench/bigframe/run.sh, docs/scale-out.md.)
  double overhead_factor = 100.0;
  std::size_t preview_pixels = 1280 * 720;  // 4K: a 1280x720 preview (two of them, 22 MB, not 50)
  StorageHealth* storage = nullptr;  // failed and successful writes reported here, and its gate obeyed
  // Graceful stop (SIGTERM): a running job finishes the pass it is in (passes last about a second),
  // saves a checkpoint there and goes back to the queue; one still in its pass after this long is
  // stopped mid-pass and resumes from its last periodic checkpoint.
  std::chrono::milliseconds drain_timeout{10000};
};

class WorkerPool {
public:
  WorkerPool(JobQueue& queue, ResultStore& store, Metrics& metrics, Logger& log, WorkerOptions options);
  ~WorkerPool();  // stop(): running jobs are checkpointed and released, to resume at the next start
  WorkerPool(const WorkerPool&) = delete;
  WorkerPool& operator=(const WorkerPool&) = delete;

  void stop();
  // Trips the StopToken of the job if this process renders it (now or as soon as it starts).
  void cancelLocal(const std::string& id);

private:
  struct Running {
    StopToken stop;
  };
  void loop(int index);
  void runJob(const JobRecord& job, const std::string& worker);
  void crashHook(const JobRecord& job) const;  // LUCENT_TEST_CRASH_MARKER (tests only)
  StopToken registerJob(const std::string& id);
  void unregisterJob(const std::string& id);

  JobQueue& queue_;
  ResultStore& store_;
  Metrics& metrics_;
  Logger& log_;
  WorkerOptions options_;
  std::mutex mutex_;
  std::unordered_map<std::string, StopToken> running_;
  std::set<std::string> pendingCancels_;
  StopToken shutdown_;  // stop() trips it; workers then trip their job's token and release the job
  std::vector<std::thread> threads_;
};

}  // namespace lucent::server
