#include "server/jobs/redis/RedisPassWorker.h"

#include <fcntl.h>
#include <sys/resource.h>
#include <unistd.h>

#include <cerrno>
#include <cstring>

#include <condition_variable>
#include <filesystem>
#include <fstream>
#include <random>

#include "renderer/core/Error.h"
#include "renderer/core/Timer.h"

namespace lucent::server {

using redis::RedisClient;
using redis::RedisError;
using redis::RedisUnavailable;

namespace {

std::string defaultName() {
  char host[256] = {0};
  if (gethostname(host, sizeof host - 1) != 0) std::snprintf(host, sizeof host, "host");
  std::random_device rd;
  char buf[320];
  std::snprintf(buf, sizeof buf, "%s-%d-%08x", host, int(getpid()), unsigned(rd()));
  return buf;
}

// CPU time of the calling thread in microseconds.
std::uint64_t threadCpuUs() { return std::uint64_t(threadCpuNs()) / 1000u; }

// Adds the calling thread's CPU time since the last lap to a phase counter (PassWorkerStats::cpu_*).
class CpuLaps {
public:
  CpuLaps() : last_(threadCpuUs()) {}
  // Returns the lap's microseconds.
  std::uint64_t lap(std::atomic<std::uint64_t>& bucket) {
    const std::uint64_t now = threadCpuUs(), us = now - last_;
    bucket += us;
    last_ = now;
    return us;
  }

private:
  std::uint64_t last_;
};

// Watches one claimed range from its own thread and connection: heartbeats the claim while it is ours,
// and trips the StopToken when the job is cancelled or ended, the claim was taken over, or the job's
// time budget ran out. Redis being unreachable does not stop the render: the result is committed once
// Redis is back (if the claim survived).
class RangeWatcher {
public:
  // `client`: the worker's watch connection (kept across ranges; used by one watcher at a time).
  RangeWatcher(const RedisPassScheduler& sched, const RangeTask& task, StopToken stop, const PassWorkerOptions& o,
               RedisClient& client, std::atomic<std::uint64_t>& cpu_us)
      : sched_(sched.options()), task_(task), stop_(std::move(stop)), options_(o), client_(client), cpu_us_(cpu_us),
        thread_([this] { run(); }) {}
  ~RangeWatcher() { finish(); }

  // Stops watching; returns why the range was stopped ("" = it was not).
  std::string finish() {
    {
      std::lock_guard lock(mutex_);
      done_ = true;
    }
    cv_.notify_all();
    if (thread_.joinable()) thread_.join();
    return reason_;
  }

private:
  void run() {
    CpuLaps cpu;
    runLoop();
    cpu.lap(cpu_us_);
  }

  void runLoop() {
    auto next_beat = std::chrono::steady_clock::now() + sched_.options().heartbeat;
    std::unique_lock lock(mutex_);
    while (!done_) {
      cv_.wait_for(lock, options_.watch_interval, [&] { return done_; });
      if (done_) break;
      lock.unlock();
      std::string reason;
      try {
        const auto w = sched_.watch(client_, task_.job);
        if (w.stop) reason = w.reason;
        if (reason.empty() && options_.heartbeats && std::chrono::steady_clock::now() >= next_beat) {
          if (!sched_.heartbeat(client_, task_)) reason = "lost";
          next_beat = std::chrono::steady_clock::now() + sched_.options().heartbeat;
        }
      } catch (const RedisUnavailable&) {
        // Keep rendering; the client reconnects with backoff on the next poll.
      } catch (const RedisError&) {
      }
      lock.lock();
      if (!reason.empty()) {
        reason_ = reason;
        stop_.requestStop();
        break;
      }
    }
  }

  RedisPassScheduler sched_;
  RangeTask task_;
  StopToken stop_;
  const PassWorkerOptions& options_;
  RedisClient& client_;
  std::atomic<std::uint64_t>& cpu_us_;
  std::mutex mutex_;
  std::condition_variable cv_;
  bool done_ = false;
  std::string reason_;
  std::thread thread_;
};

// Writes `bytes` to `path` through a temporary file and a rename, so that a reader sees the old file or
// the whole new one. Two workers writing the same unit (a stale one and its successor) write the same
// bytes: rendering is a pure function of the unit. Every write and the close are checked: a full or
// failing spool throws IoError with its errno (and leaves no temporary file).
void writeFileAtomic(const std::filesystem::path& path, const std::string& bytes) {
  std::error_code ec;
  std::filesystem::create_directories(path.parent_path(), ec);
  if (ec) throw IoError(ec.value(), "spool: cannot create " + path.parent_path().string() + ": " + ec.message());
  char suffix[32];
  std::snprintf(suffix, sizeof suffix, ".tmp%d-%08x", int(getpid()), unsigned(std::random_device{}()));
  const std::filesystem::path tmp = path.string() + suffix;
  const auto fail = [&](int err, const char* what) {
    std::error_code ignored;
    std::filesystem::remove(tmp, ignored);
    throw IoError(err, std::string("spool: cannot ") + what + " " + tmp.string() + ": " + std::strerror(err));
  };
  const int fd = ::open(tmp.c_str(), O_WRONLY | O_CREAT | O_TRUNC | O_CLOEXEC, 0644);
  if (fd < 0) fail(errno, "create");
  std::size_t done = 0;
  while (done < bytes.size()) {
    const ssize_t n = ::write(fd, bytes.data() + done, bytes.size() - done);
    if (n < 0 && errno == EINTR) continue;
    if (n <= 0) {
      const int err = n < 0 ? errno : ENOSPC;
      ::close(fd);
      fail(err, "write");
    }
    done += std::size_t(n);
  }
  if (::close(fd) != 0) fail(errno, "close");
  std::filesystem::rename(tmp, path, ec);
  if (ec) {
    std::error_code ignored;
    std::filesystem::remove(tmp, ignored);
    throw IoError(ec.value(), "spool: cannot rename onto " + path.string() + ": " + ec.message());
  }
}

}  // namespace

bool RangeRenderer::renderTile(const Tile&, std::uint64_t, std::uint32_t, const StopToken&, Film&, Counters&) {
  throw Error("this renderer renders whole frames only");
}

RedisPassWorker::RedisPassWorker(RedisQueueOptions queue, PassWorkerOptions options, Logger* log)
    : sched_(std::move(queue)), options_(std::move(options)), log_(log),
      name_(options_.name.empty() ? defaultName() : options_.name), client_(sched_.options().client),
      watch_client_(sched_.options().client) {
  if (!options_.factory) throw std::invalid_argument("RedisPassWorker needs a renderer factory");
}

RedisPassWorker::~RedisPassWorker() {
  stop();
  join();
}

void RedisPassWorker::start() {
  if (thread_.joinable()) return;
  stopping_ = false;
  thread_ = std::thread([this] { loop(); });
}

void RedisPassWorker::stop() {
  stopping_ = true;
  std::lock_guard lock(current_mutex_);
  current_stop_.requestStop();
}

void RedisPassWorker::join() {
  if (thread_.joinable()) thread_.join();
}

void RedisPassWorker::log(LogLevel level, std::string_view event, const std::vector<Logger::Field>& fields) {
  if (!log_ || !log_->enabled(level)) return;
  std::vector<Logger::Field> f{{"worker", name_}};
  f.insert(f.end(), fields.begin(), fields.end());
  log_->log(level, event, f);
}

void RedisPassWorker::loop() {
  bool down = false;
  while (!stopping_) {
    try {
      runOnce(sched_.options().block);
      if (down) log(LogLevel::Info, "redis_reconnected", {});
      down = false;
    } catch (const RedisUnavailable& e) {
      if (!down) {
        ++stats_.redis_errors;
        log(LogLevel::Warn, "redis_unavailable", {{"error", e.what()}});
      }
      down = true;
      // waitConnected backs off exponentially; wake up now and then to notice stop().
      while (!stopping_ && !client_.waitConnected(std::chrono::steady_clock::now() + std::chrono::milliseconds(200))) {
      }
    } catch (const std::exception& e) {
      // A protocol surprise or a bug in one job must not take the worker down; pause to avoid a spin.
      log(LogLevel::Error, "worker_error", {{"error", e.what()}});
      std::this_thread::sleep_for(std::chrono::milliseconds(200));
    }
  }
  // Where this worker's CPU went (seconds by phase; docs/scale-out.md, tests/bench/bigframe).
  if (log_ && log_->enabled(LogLevel::Info)) {
    const auto sec = [](const std::atomic<std::uint64_t>& us) { return double(us.load()) / 1e6; };
    log_->log(LogLevel::Info, "worker_cpu", {{"worker", name_}},
              {{"units", double(stats_.ranges.load())}, {"claim_s", sec(stats_.cpu_claim_us)},
               {"load_s", sec(stats_.cpu_load_us)}, {"render_s", sec(stats_.cpu_render_us)},
               {"store_s", sec(stats_.cpu_store_us)}, {"commit_s", sec(stats_.cpu_commit_us)},
               {"merge_s", sec(stats_.cpu_merge_us)}, {"sweep_s", sec(stats_.cpu_sweep_us)},
               {"watch_s", sec(stats_.cpu_watch_us)}, {"committed", double(stats_.committed.load())},
               {"stale", double(stats_.stale.load())}, {"duplicates", double(stats_.duplicates.load())},
               {"reclaimed", double(stats_.reclaimed.load())}});
  }
}

RangeRenderer& RedisPassWorker::rendererFor(const std::string& job) {
  if (cached_job_ != job || !cached_renderer_) {
    cached_renderer_.reset();
    cached_job_.clear();
    const redis::Reply scene = client_.command({"HGET", sched_.jobKey(job), "scene"});
    if (scene.isNil()) throw SceneError("", "job record has no scene");
    cached_renderer_ = options_.factory(scene.asString());
    cached_job_ = job;
  }
  return *cached_renderer_;
}

bool RedisPassWorker::runOnce(std::chrono::milliseconds block) {
  CpuLaps cpu;
  const auto now = std::chrono::steady_clock::now();
  if (options_.sweep_interval.count() > 0 && now >= next_sweep_) {
    // One sweeper at a time across the cluster: a short lock, not a correctness requirement (every
    // sweep step is itself atomic), just to avoid N workers doing the same scan.
    const redis::Reply got = client_.command({"SET", sched_.options().prefix + "sweep-lock", name_, "NX", "PX",
                                              std::to_string(options_.sweep_interval.count())});
    if (got.isString()) {
      ClaimStats cs;
      sched_.sweep(client_, &cs);
      stats_.reissued += cs.reissued;
    }
    next_sweep_ = now + options_.sweep_interval;
  }
  cpu.lap(stats_.cpu_sweep_us);

  // While the spool refuses writes, this process claims no new unit but one trial (the unit whose
  // film waits for the spool is it, see storeTileFilmHeld).
  bool trial = false;
  if (options_.storage && !options_.storage->admit(trial)) {
    std::this_thread::sleep_for(std::min(block, std::chrono::milliseconds(200)));
    return false;
  }
  struct TrialEnd {
    StorageHealth* storage;
    bool trial, tried = false;
    ~TrialEnd() {
      if (trial) storage->trialEnded(tried);
    }
  } trialEnd{options_.storage, trial};

  ClaimStats cs;
  const std::optional<RangeTask> task = sched_.claim(client_, name_, block, &cs);
  trialEnd.tried = task.has_value();
  stats_.reclaimed += cs.reclaimed;
  stats_.poisoned += cs.poisoned;
  stats_.reissued += cs.reissued;
  if (!task) {
    cpu.lap(stats_.cpu_claim_us);
    return false;
  }

  const std::optional<JobState> st = sched_.start(client_, *task);
  if (!st || *st != JobState::Running) {
    sched_.drop(client_, *task);
    ++stats_.dropped;
    return true;
  }

  RangeRenderer* renderer = nullptr;
  try {
    renderer = &rendererFor(task->job);
  } catch (const SceneError& e) {
    // Deterministic: every worker would refuse this scene the same way. Fail the job now.
    const std::string msg = e.pointer().empty() ? e.what() : e.pointer() + ": " + e.what();
    sched_.fail(client_, task->job, msg);
    log(LogLevel::Warn, "job_failed", {{"job", task->job}, {"error", msg}});
    return true;
  } catch (const RedisUnavailable&) {
    throw;
  } catch (const std::exception& e) {
    ++stats_.errors;
    sched_.release(client_, *task, e.what());
    return true;
  }

  // A unit of a tiled job renders on top of its tile's film from the spool.
  std::optional<TileGrid> grid;
  Film tile_film;
  if (task->tile >= 0) {
    try {
      grid = sched_.tileGrid(client_, task->job);
      if (!grid || task->tile >= grid->count()) throw Error("job has no tile " + std::to_string(task->tile));
      if (sched_.options().spool.empty()) throw Error("tiled job, but this worker has no spool folder (queue parameter spool=)");
      tile_film = loadTileFilm(*task, *grid, *renderer);
    } catch (const RedisUnavailable&) {
      throw;
    } catch (const std::exception& e) {
      ++stats_.errors;
      log(LogLevel::Warn, "range_error", {{"job", task->job}, {"error", e.what()}});
      sched_.release(client_, *task, e.what());
      return true;
    }
  }

  cpu.lap(stats_.cpu_load_us);  // (with the claim's start and the renderer's set-up)

  StopToken stop;
  {
    std::lock_guard lock(current_mutex_);
    current_stop_ = stop;
    if (stopping_) stop.requestStop();
  }
  const auto render_start = std::chrono::steady_clock::now();
  rusage ru0{};
  getrusage(RUSAGE_THREAD, &ru0);
  Film& film = grid ? tile_film : range_film_;  // the range film is reused across ranges: same size within a job
  Counters counters;
  bool complete = false;
  std::string reason;
  {
    RangeWatcher watcher(sched_, *task, stop, options_, watch_client_, stats_.cpu_watch_us);
    // A whole-frame range from sample 0 shows its film as the job's preview now and then: an adaptive
    // job is one such range, and nothing is merged before it ends.
    renderer->preview = nullptr;
    if (!grid && task->first == 0 && options_.preview_interval.count() > 0) {
      auto last = std::chrono::steady_clock::now();
      renderer->preview = [this, &last, job = task->job](const Film& f, std::uint64_t spp) {
        const auto now = std::chrono::steady_clock::now();
        if (now - last < options_.preview_interval) return;
        last = now;
        try {
          if (sched_.publishPreview(client_, job, f, spp)) ++stats_.previews;
        } catch (const std::exception& e) {
          // Redis refused or is away: the range goes on (its commit meets the same Redis and copes).
          log(LogLevel::Warn, "preview_failed", {{"job", job}, {"error", e.what()}});
        }
      };
    }
    try {
      complete = grid ? renderer->renderTile(grid->rect(task->tile), task->first, task->count, stop, film, counters)
                      : renderer->render(task->first, task->count, stop, film, counters);
      renderer->preview = nullptr;
    } catch (const std::exception& e) {
      renderer->preview = nullptr;
      watcher.finish();
      ++stats_.errors;
      cached_renderer_.reset();  // its state may be inconsistent after a throw
      cached_job_.clear();
      log(LogLevel::Warn, "range_error", {{"job", task->job}, {"error", e.what()}});
      sched_.release(client_, *task, e.what());
      return true;
    }
    reason = watcher.finish();
  }
  const std::uint64_t render_us = cpu.lap(stats_.cpu_render_us);
  const double render_wall = std::chrono::duration<double>(std::chrono::steady_clock::now() - render_start).count();
  rusage ru1{};
  getrusage(RUSAGE_THREAD, &ru1);
  // One line per rendered unit (debug), stopped ones too: how often each unit was rendered and what its
  // rendering cost, in CPU and wall seconds (tests/bench/bigframe/cluster_bench.py --units).
  const auto logUnit = [&](const std::string& outcome) {
    if (!log_ || !log_->enabled(LogLevel::Debug)) return;
    log_->log(LogLevel::Debug, "unit_rendered", {{"worker", name_}, {"job", task->job}, {"result", outcome}},
              {{"tile", double(task->tile)}, {"first", double(task->first)}, {"count", double(task->count)},
               {"deliveries", double(task->deliveries)}, {"render_cpu_s", double(render_us) / 1e6},
               {"render_wall_s", render_wall},
               {"render_sys_s", double(ru1.ru_stime.tv_sec - ru0.ru_stime.tv_sec) +
                                    double(ru1.ru_stime.tv_usec - ru0.ru_stime.tv_usec) / 1e6},
               {"render_minflt", double(ru1.ru_minflt - ru0.ru_minflt)},
               {"render_nivcsw", double(ru1.ru_nivcsw - ru0.ru_nivcsw)},
               {"render_nvcsw", double(ru1.ru_nvcsw - ru0.ru_nvcsw)}});
  };
  if (!complete || stop.stopRequested()) {
    // A stopped render leaves the session mid-range; prepare afresh for the next range (cheap next to
    // the cost of ever committing a range rendered from a disturbed state).
    cached_renderer_.reset();
    cached_job_.clear();
    logUnit("stopped" + (reason.empty() ? std::string() : ": " + reason));
    if (reason == "cancelled" || reason == "ended" || reason == "gone") {
      sched_.drop(client_, *task);
      ++stats_.dropped;
    } else if (reason == "lost") {
      ++stats_.stale;  // a peer owns it now; nothing of ours to undo
    } else {
      // Our own stop() or the job's time budget: give the range back; the merge ends a job whose
      // budget ran out.
      sched_.release(client_, *task, "");
      if (sched_.merge(client_, task->job).finished) ++stats_.finished;
    }
    return true;
  }
  ++stats_.ranges;

  CommitResult result = CommitResult::Stale;
  if (grid) {
    try {
      // The film first, then the commit: a committed tile's film is always in the spool.
      std::string held;
      if (!storeTileFilmHeld(*task, film, held)) {
        // Stopped while it waited for the spool: the same outcomes as a stopped render.
        if (held == "cancelled" || held == "ended" || held == "gone") {
          sched_.drop(client_, *task);
          ++stats_.dropped;
        } else if (held == "lost") {
          ++stats_.stale;
        } else {
          sched_.release(client_, *task, "");
        }
        return true;
      }
      cpu.lap(stats_.cpu_store_us);
      result = commitTile(*task, *grid, film, counters);
    } catch (const RedisUnavailable&) {
      throw;
    } catch (const RedisError&) {
      throw;
    } catch (const std::exception& e) {  // the spool: full, gone, not writable
      ++stats_.errors;
      log(LogLevel::Warn, "range_error", {{"job", task->job}, {"error", e.what()}});
      sched_.release(client_, *task, e.what());
      return true;
    }
  } else {
    film.serializeInto(range_bytes_);
    cpu.lap(stats_.cpu_store_us);
    result = commitRetrying(*task, [&] { return sched_.commit(client_, *task, range_bytes_, counters); });
  }
  cpu.lap(stats_.cpu_commit_us);
  switch (result) {
    case CommitResult::Committed: {
      ++stats_.committed;
      if (grid && task->first > 0) {
        // The tile has moved on: the film it rendered on top of is no longer needed.
        std::error_code ec;
        std::filesystem::remove(sched_.tileFilmPath(task->job, task->tile, task->first), ec);
      }
      const MergeOutcome m = sched_.merge(client_, task->job);
      if (m.finished) {
        ++stats_.finished;
        if (grid) {
          std::error_code ec;
          std::filesystem::remove_all(sched_.spoolDir(task->job), ec);
        }
        log(LogLevel::Info, "job_done", {{"job", task->job}, {"spp", std::to_string(m.merged_spp)}});
      } else {
        sched_.issue(client_, task->job);
      }
      break;
    }
    case CommitResult::Stale: ++stats_.stale; break;
    case CommitResult::Duplicate: ++stats_.duplicates; break;
    case CommitResult::Dropped: ++stats_.dropped; break;
  }
  cpu.lap(stats_.cpu_merge_us);
  logUnit(result == CommitResult::Committed ? "committed"
          : result == CommitResult::Stale     ? "stale"
          : result == CommitResult::Duplicate ? "duplicate"
                                              : "dropped");
  return true;
}

CommitResult RedisPassWorker::commitRetrying(const RangeTask& task, const std::function<CommitResult()>& commit) {
  for (;;) {
    try {
      return commit();
    } catch (const RedisUnavailable&) {
      // The commit is fenced, so retrying after a lost reply is safe: it either finds the claim still
      // ours or reports it stale. Keep the rendered result across a Redis restart.
      if (stopping_) throw;
      ++stats_.redis_errors;
      log(LogLevel::Warn, "redis_unavailable", {{"during", "commit"}, {"job", task.job}});
      while (!stopping_ && !client_.waitConnected(std::chrono::steady_clock::now() + std::chrono::milliseconds(200))) {
      }
    }
  }
}

Film RedisPassWorker::loadTileFilm(const RangeTask& task, const TileGrid& grid, RangeRenderer& renderer) {
  const Tile r = grid.rect(task.tile);
  if (task.first == 0) return renderer.makeFilm(r.x1 - r.x0, r.y1 - r.y0);
  const std::string path = sched_.tileFilmPath(task.job, task.tile, task.first);
  std::ifstream in(path, std::ios::binary | std::ios::ate);
  if (!in) throw Error("spool: no film " + path + " (is the spool folder shared by every worker?)");
  // One read of the whole file into the reused buffer (not a character-wise stream iterator: ~3 MB a
  // unit at 256-pixel tiles).
  const std::streamoff size = in.tellg();
  in.seekg(0);
  range_bytes_.resize(std::size_t(std::max<std::streamoff>(0, size)));
  if (size < 0 || !in.read(range_bytes_.data(), size)) throw Error("spool: cannot read " + path);
  Film film = Film::deserialize(range_bytes_);
  if (film.width() != r.x1 - r.x0 || film.height() != r.y1 - r.y0) throw Error("spool: film " + path + " of the wrong size");
  return film;
}

void RedisPassWorker::storeTileFilm(const RangeTask& task, const Film& film) {
  film.serializeInto(range_bytes_);
  writeFileAtomic(sched_.tileFilmPath(task.job, task.tile, task.first + task.count), range_bytes_);
}

void RedisPassWorker::reportSpool(const IoError* failure) {
  if (options_.storage) {
    if (failure)
      options_.storage->failed(StorageArea::Spool, std::string(storageErrorCode(failure->errorNumber())), failure->what());
    else
      options_.storage->succeeded(StorageArea::Spool);
  } else if (failure && spool_failing_.empty()) {
    log(LogLevel::Warn, "spool_failing", {{"error", failure->what()}});
  } else if (!failure && !spool_failing_.empty()) {
    log(LogLevel::Info, "spool_recovered", {});
  }
  const bool recovered = !failure && !spool_failing_.empty();
  spool_failing_ = failure ? failure->what() : std::string();
  if (!failure && !recovered) return;
  // The farm's view (RedisQueue::remoteStorageFailures: the API's /healthz and /metrics): one field per
  // failing worker, stamped at every failed try (older than two minutes: a worker that is gone),
  // removed when its spool works again.
  try {
    if (failure) {
      char at[32];
      std::snprintf(at, sizeof at, "%.3f", unixNow());
      client_.command({"HSET", sched_.options().prefix + "storage", name_,
                       std::string(at) + " spool " + std::string(storageErrorCode(failure->errorNumber())) + " " +
                           failure->what()});
    } else {
      client_.command({"HDEL", sched_.options().prefix + "storage", name_});
    }
  } catch (const std::exception&) {
    // Advisory: this worker's own log and storage health have it.
  }
}

bool RedisPassWorker::storeTileFilmHeld(const RangeTask& task, const Film& film, std::string& reason) {
  const auto tryStore = [&] {
    try {
      storeTileFilm(task, film);
      reportSpool(nullptr);
      return true;
    } catch (const IoError& e) {
      reportSpool(&e);
      return false;
    }
  };
  if (tryStore()) return true;
  // Hold the unit: its claim is kept alive by the watcher's heartbeats, so it is neither redelivered
  // (which would count towards poison) nor lost, and the film in memory is written once space is back.
  StopToken stop;
  RangeWatcher watcher(sched_, task, stop, options_, watch_client_, stats_.cpu_watch_us);
  for (auto backoff = std::chrono::milliseconds(1000);; backoff = std::min(std::chrono::milliseconds(30000), 2 * backoff)) {
    for (auto end = std::chrono::steady_clock::now() + backoff;
         std::chrono::steady_clock::now() < end && !stop.stopRequested() && !stopping_;)
      std::this_thread::sleep_for(std::chrono::milliseconds(50));
    if (stop.stopRequested() || stopping_) {
      reason = watcher.finish();
      if (reason.empty()) reason = "stopping";
      return false;
    }
    if (tryStore()) return true;
  }
}

CommitResult RedisPassWorker::commitTile(const RangeTask& task, const TileGrid& grid, const Film& film,
                                         const Counters& counters) {
  const double error = film.errorEstimate();
  std::vector<float> rgb(3 * std::size_t(film.width()) * std::size_t(film.height()));
  film.resolveRows(0, film.height(), rgb.data());
  return commitRetrying(task, [&] { return sched_.commitTile(client_, task, grid, error * error, rgb, counters); });
}

}  // namespace lucent::server
