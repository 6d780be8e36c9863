#pragma once
// A worker of the Redis queue (issue 9): claims sample ranges of any job from the RedisPassScheduler,
// renders them with RenderSession::renderSamples (a pure function of scene, seed and sample range),
// commits each range's film under the fencing check and merges committed ranges in range order.
// `lucentd --role worker --queue redis://...` runs `--workers` of these, one thread each.
//
// While a range renders, a watcher thread (own connection) heartbeats the claim (XCLAIM JUSTID) and
// polls the job: a cancel, the end of the job or the loss of the claim trips the StopToken, so the
// render stops within one tile. A worker killed with -9 loses only the range it was rendering.
#include <atomic>
#include <chrono>
#include <cstdint>
#include <filesystem>
#include <functional>
#include <memory>
#include <string>
#include <thread>

#include "renderer/core/Counters.h"
#include "renderer/core/Error.h"
#include "renderer/core/StopToken.h"
#include "renderer/image/Film.h"
#include "renderer/scene/SceneParser.h"
#include "server/api/Api.h"
#include "server/jobs/StorageHealth.h"
#include "server/jobs/redis/RedisPassScheduler.h"

namespace lucent::server {

// Renders ranges of one job on one worker (one prepared scene, reused for the job's next ranges).
class RangeRenderer {
public:
  virtual ~RangeRenderer() = default;
  // Renders samples [first, first + count) of every pixel into `out` (a film holding only that range).
  // Returns false if stopped early (then `out` is to be discarded). Throws on render errors.
  virtual bool render(std::uint64_t first, std::uint32_t count, const StopToken& stop, Film& out,
                      Counters& counters) = 0;
  // Adds samples [first, first + count) of the frame pixels of `rect` to `tile` (a film of the rect's
  // size, holding the tile's samples before `first`): one unit of a tiled job. Returns false if stopped
  // early. The default throws: a renderer of whole frames only.
  virtual bool renderTile(const Tile& rect, std::uint64_t first, std::uint32_t count, const StopToken& stop,
                          Film& tile, Counters& counters);
  // An empty film of the job's kind for a tile (a job that denoises keeps sample variance and features).
  virtual Film makeFilm(int width, int height) { return Film(width, height); }

  // Set by the worker for a range that starts at sample 0 (an adaptive job's one range, the first range
  // of any job): render() may call it between pieces of the range with the film of the samples so far
  // (samples [first, first + spp)), which is then the job's own image at that spp, so the worker can
  // publish it as a preview before the range commits. Renderers that render in one piece never call it.
  using Preview = std::function<void(const Film& film, std::uint64_t spp)>;
  Preview preview;
};

// Builds the renderer of a job from its scene document. Throws SceneError for a scene that does not
// parse here (the job then fails at once: every worker would refuse it the same way).
using RangeRendererFactory = std::function<std::unique_ptr<RangeRenderer>(const std::string& scene)>;

class BlobCache;

// The production factory: parseScene (with the server's assets folder and limits) + RenderSession with
// `threads` render threads (0 = the scene's own setting, which defaults to all cores). With `blobs`, the
// blobs a job's "assets" manifest names are fetched into that cache (from the API) and held there
// while the job's renderer lives; without it, `parse.blob_path` resolves them (the API's own store
// when the worker runs inside the API process).
RangeRendererFactory sessionRendererFactory(ParseOptions parse, int threads, std::shared_ptr<BlobCache> blobs = nullptr);

struct PassWorkerOptions {
  std::string name;                   // consumer name; empty: "<host>-<pid>-<random>"
  RangeRendererFactory factory;       // required
  std::chrono::milliseconds sweep_interval{2000};  // housekeeping (RedisPassScheduler::sweep), 0 = never
  std::chrono::milliseconds watch_interval{100};   // how often the job is polled for cancel while rendering
  bool heartbeats = true;             // tests switch it off to play a hung worker
  // A range from sample 0 that is still rendering publishes its film as the job's preview this often
  // (RedisPassScheduler::publishPreview): an adaptive job is one range, which would otherwise show
  // nothing until it ends. 0 = never.
  std::chrono::milliseconds preview_interval{1000};
  // Spool writes the disk refuses are reported here, and its gate obeyed (docs/scale-out.md, "A full
  // spool"); nullptr: logged once per change only.
  StorageHealth* storage = nullptr;
};

struct PassWorkerStats {
  std::atomic<std::uint64_t> ranges{0};       // ranges rendered to the end
  std::atomic<std::uint64_t> committed{0};
  std::atomic<std::uint64_t> stale{0};        // commits refused by the fencing check
  std::atomic<std::uint64_t> duplicates{0};
  std::atomic<std::uint64_t> dropped{0};      // ranges abandoned because the job ended or was cancelled
  std::atomic<std::uint64_t> errors{0};       // render exceptions (range released for another try)
  std::atomic<std::uint64_t> finished{0};     // jobs this worker completed
  std::atomic<std::uint64_t> reclaimed{0};
  std::atomic<std::uint64_t> poisoned{0};
  std::atomic<std::uint64_t> reissued{0};
  std::atomic<std::uint64_t> redis_errors{0};  // Redis unreachable episodes
  std::atomic<std::uint64_t> previews{0};      // previews published by ranges still rendering
  // CPU microseconds of this worker's threads by phase (CLOCK_THREAD_CPUTIME_ID), to tell the farm's
  // own work from rendering (docs/scale-out.md): claim + start, loading a tile film from the spool,
  // rendering, storing the film (serialize + write), the commit (error estimate, pixels, packing, the
  // script), merge + issue + spool clean-up, sweeps, and the watcher threads (polls and heartbeats).
  std::atomic<std::uint64_t> cpu_claim_us{0}, cpu_load_us{0}, cpu_render_us{0}, cpu_store_us{0},
      cpu_commit_us{0}, cpu_merge_us{0}, cpu_sweep_us{0}, cpu_watch_us{0};
};

class RedisPassWorker {
public:
  RedisPassWorker(RedisQueueOptions queue, PassWorkerOptions options, Logger* log = nullptr);
  ~RedisPassWorker();
  RedisPassWorker(const RedisPassWorker&) = delete;
  RedisPassWorker& operator=(const RedisPassWorker&) = delete;

  void start();  // runs the claim loop on its own thread until stop()
  // Stops the loop; a range being rendered is stopped and given back (released) for another worker.
  void stop();
  void join();

  // One iteration on the calling thread: claim (waiting up to `block`), render, commit, merge.
  // True if a range was claimed. Redis errors propagate (the loop in start() backs off and retries).
  bool runOnce(std::chrono::milliseconds block);

  const std::string& name() const { return name_; }
  const PassWorkerStats& stats() const { return stats_; }

private:
  void loop();
  RangeRenderer& rendererFor(const std::string& job);
  // Commits with retries across a Redis outage (the commit is fenced: a retry after a lost reply is safe).
  CommitResult commitRetrying(const RangeTask& task, const std::function<CommitResult()>& commit);
  // Loads the film a tiled unit renders on top of (its tile's samples before the unit) from the spool.
  Film loadTileFilm(const RangeTask& task, const TileGrid& grid, RangeRenderer& renderer);
  // Stores a rendered tile film in the spool (temp file + rename). Throws IoError.
  void storeTileFilm(const RangeTask& task, const Film& film);
  // The same, holding the unit while the spool refuses it: retried with backoff (1 s doubling to 30 s)
  // with the claim heartbeated. False when the unit was stopped meanwhile (`reason`: cancelled, ended,
  // gone, lost, stopping).
  bool storeTileFilmHeld(const RangeTask& task, const Film& film, std::string& reason);
  void reportSpool(const IoError* failure);  // nullptr: a spool write succeeded
  // Commits a stored tile film (the tile's pixels go to the preview, and to the durable image at its
  // last range).
  CommitResult commitTile(const RangeTask& task, const TileGrid& grid, const Film& film, const Counters& counters);
  void log(LogLevel level, std::string_view event, const std::vector<Logger::Field>& fields);

  RedisPassScheduler sched_;
  PassWorkerOptions options_;
  Logger* log_;
  std::string name_;
  redis::RedisClient client_;
  redis::RedisClient watch_client_;  // the watcher threads' connection (one range at a time)
  std::atomic<bool> stopping_{false};
  StopToken current_stop_;  // of the range being rendered (tripped by stop())
  std::mutex current_mutex_;
  std::thread thread_;
  std::chrono::steady_clock::time_point next_sweep_{};
  std::string cached_job_;
  Film range_film_;         // the range being rendered, and its serialized form: allocated once, reused
  std::string range_bytes_;
  std::unique_ptr<RangeRenderer> cached_renderer_;
  std::string spool_failing_;  // the last spool error while it fails ("" = it works)
  PassWorkerStats stats_;
};

}  // namespace lucent::server
