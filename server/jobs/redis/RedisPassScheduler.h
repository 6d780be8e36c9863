#pragma once
// The distributed pass scheduler behind the Redis queue (issue 9): the data layout in Redis and every
// atomic step on it, used by the API side (RedisQueue) and by the worker processes (RedisPassWorker).
//
// A job is split into sample ranges [first, first + count) ("passes"). Each range is one entry of a
// Redis stream (one stream per priority band, one consumer group "workers"), so any idle worker of any
// process claims the next range of any job:
//   * claim     XREADGROUP, highest band first; entries idle longer than the visibility timeout are
//               taken over with XCLAIM (their worker died or hangs), counting deliveries.
//   * heartbeat a live worker keeps its claim with XCLAIM ... JUSTID on itself (idle time reset,
//               delivery count unchanged), only while the claim is still its own.
//   * commit    a Lua script stores the range's film only if the claim is still this worker's and this
//               delivery's (fencing token = consumer + delivery count), so a stale worker that wakes up
//               after its range was reclaimed can never commit a second result.
//   * merge     committed ranges are added to the job's film strictly in range order (WATCH/MULTI on the
//               job record), so the same seed gives the same bits on 1 or N workers whatever order the
//               ranges finished in; the merge that reaches the stop condition completes the job, once.
//   * poison    an entry whose delivery count reached max_deliveries is not rendered again: the job
//               ends failed with its error and the entry goes to the dead-letter stream.
//   * trimmed   a stream entry deleted while pending (XADD MAXLEN, XTRIM) is recovered from the
//               entry index hash and issued again; nothing is lost and nothing crashes.
// Redis persists streams, PELs and hashes in its AOF, so a restarted Redis resumes every job.
//
// Keys (P = options.prefix, default "lucent:"):
//   P seq                counter for submission order      P jobs     zset id by seq (listing)
//   P queued / running   zsets of ids in that state        P nstate   hash: terminal state -> count
//   P q:<band>           range stream of one priority      P entries  hash "<band>:<entry>" -> "id first count"
//   P dead               dead-letter stream                P cancels  stream of cancel requests
//   P job:<id>           hash: the record + scheduling fields (target_spp, range_spp, issued, merged, ...)
//   P job:<id>:entries   set of its outstanding "<band>:<entry>"   P job:<id>:done  set of committed firsts
//   P job:<id>:r:<first> one committed range's film (until merged)  P job:<id>:film  merged film
//   P job:<id>:img       latest resolved image                       P job:<id>:ev    event stream
//   P job:<id>:counters  hash of summed render counters (committed ranges only)
//   P job:<id>:dimg      jobs that denoise: the latest denoised image (field dimg_spp of the record)
//   P job:<id>:workers   hash consumer -> ranges it committed
// Tiled jobs (fields tiles, tile_px, width, height in the record; `merged` is then the spp every tile has
// reached) have entries "id first count tile" and instead of the films:
//   P job:<id>:tm        hash tile -> its spp      P job:<id>:est  hash "<spp>:<tile>" -> "variance pixels"
//   P job:<id>:estn      hash spp -> tiles there   SPOOL/<id>/t<tile>-s<spp>.film  the tile's film
//   P job:<id>:fin       hash tile -> its final pixels, compressed (encodeTilePixels): the durable image
//   P job:<id>:img       the preview, in memory only (never logged); :imgfin the set of tiles whose
//                        final pixels it holds (fewer than :fin after a Redis restart: restored on read)
#include <algorithm>
#include <chrono>
#include <cstdint>
#include <map>
#include <memory>
#include <mutex>
#include <optional>
#include <string>
#include <vector>

#include "renderer/core/Counters.h"
#include "renderer/core/Parallel.h"
#include "renderer/image/Film.h"
#include "server/jobs/JobQueue.h"
#include "server/jobs/redis/RedisClient.h"

namespace lucent::server {

struct RedisQueueOptions {
  redis::ClientOptions client;
  std::string prefix = "lucent:";
  std::size_t max_queued = 1000;           // submit() past this many queued jobs throws QueueFull
  int min_priority = -5, max_priority = 5;  // one stream per priority in this range; others are clamped
  std::size_t pool_size = 16;              // API-side connections
  std::chrono::milliseconds visibility_timeout{30000};  // a claim idle this long is taken over
  std::chrono::milliseconds heartbeat{0};  // 0: visibility_timeout / 4
  int max_deliveries = 3;                  // a range delivered this often without a commit is poison
  int ranges_per_job = 32;                 // jobs that stop at spp: split into at most this many ranges
  int min_range_spp = 16;                  // ...of at least this many samples per pixel each: a range
                                           // costs a film upload + merge whatever its spp, so 1-spp
                                           // ranges spend more time moving films than rendering
  int open_range_spp = 4;                  // jobs with seconds / target_error: ranges of this size...
  int open_window = 8;                     // ...issued at most this many ranges ahead of the merge
  // Tiles (issue 15): with a folder every worker shares (a volume), a job of more than one tile that
  // stops at spp is split into tiles x sample ranges. A unit renders one range of one tile on top of the
  // tile's film of the ranges before it (read from and written to the spool), so only a tile ever moves
  // and Redis holds metadata and the preview image. Empty: every job is split into whole-frame ranges.
  std::string spool;
  int tile_px = 256;                       // tile side in pixels
  std::chrono::milliseconds block{500};    // how long a worker blocks waiting for new ranges
  std::size_t events_maxlen = 1000;        // per-job event stream cap (approximate)
};

// A denoised frame of a job that denoises (RedisDenoise.h).
struct FarmDenoised {
  Image image;
  double error = -1;  // the denoised image's own error estimate (-1: none)
};

// One claimed range.
struct RangeTask {
  std::string band;      // stream band (priority as text)
  std::string entry;     // stream entry id
  std::string job;
  std::uint64_t first = 0;
  std::uint32_t count = 0;
  int deliveries = 1;    // delivery count of this claim: the fencing token with the consumer name
  std::string consumer;
  int tile = -1;         // the tile of a tiled job (row-major in the job's tile grid); -1: the whole frame
};

// The tile grid of a tiled job (fixed at submit from the job and the queue options).
struct TileGrid {
  int width = 0, height = 0, tile = 0;
  std::uint64_t spp = 0;  // the job's target spp: a unit ending there is its tile's last (0: unknown)
  int columns() const { return (width + tile - 1) / tile; }
  int rows() const { return (height + tile - 1) / tile; }
  int count() const { return columns() * rows(); }
  // Frame pixels [x0, x1) x [y0, y1) of tile i.
  Tile rect(int i) const {
    const int bx = i % columns(), by = i / columns();
    return {bx * tile, by * tile, std::min(width, (bx + 1) * tile), std::min(height, (by + 1) * tile)};
  }
};

enum class CommitResult {
  Committed,  // stored; the caller should merge
  Stale,      // the claim is no longer ours (reclaimed by a peer, or the job ended): result discarded
  Duplicate,  // the range was already committed (a re-issued duplicate): result discarded
  Dropped,    // the job is no longer running: result discarded, entry acknowledged
};

struct MergeOutcome {
  std::uint64_t merged_spp = 0;  // samples per pixel in the job's film after this call
  int ranges_merged = 0;         // ranges added by this call
  bool finished = false;         // this call completed the job (exactly one caller ever sees true)
};

// Everything a claim can find before a range to render (for tests and metrics).
struct ClaimStats {
  std::uint64_t reclaimed = 0;    // stale entries taken over from a dead or hanging worker
  std::uint64_t poisoned = 0;     // jobs failed for exceeding max_deliveries
  std::uint64_t reissued = 0;     // trimmed entries issued again from the entry index
};

class RedisPassScheduler {
public:
  explicit RedisPassScheduler(RedisQueueOptions options);

  const RedisQueueOptions& options() const { return options_; }
  std::string bandOf(int priority) const;
  std::vector<std::string> bandsHighFirst() const;
  std::string streamKey(const std::string& band) const { return options_.prefix + "q:" + band; }
  std::string jobKey(const std::string& id) const { return options_.prefix + "job:" + id; }
  std::string deadKey() const { return options_.prefix + "dead"; }
  std::string cancelsKey() const { return options_.prefix + "cancels"; }
  std::string eventsKey(const std::string& id) const { return jobKey(id) + ":ev"; }
  static constexpr const char* kGroup = "workers";

  // Creates every band stream and the consumer group (idempotent; also after a Redis that lost data).
  void ensureGroups(redis::RedisClient& c);

  // --- API side ---
  JobRecord submit(redis::RedisClient& c, const std::string& scene, int priority, const std::string& mode,
                   const std::string& initial_report);
  std::optional<JobRecord> get(redis::RedisClient& c, const std::string& id, bool with_scene = true);
  std::vector<JobRecord> list(redis::RedisClient& c, std::size_t limit, const std::string& before);
  std::optional<JobRecord> cancel(redis::RedisClient& c, const std::string& id);
  std::size_t queuedCount(redis::RedisClient& c);
  std::map<JobState, std::size_t> countByState(redis::RedisClient& c);
  std::optional<LiveImage> latestImage(redis::RedisClient& c, const std::string& id);
  // Its spp alone (nullopt: no image in Redis now, e.g. the never-logged preview after a restart).
  std::optional<std::uint64_t> latestImageSpp(redis::RedisClient& c, const std::string& id);
  // Jobs that denoise: the latest denoised image (job:<id>:dimg; the final one once the job is done),
  // and its spp alone.
  std::optional<LiveImage> latestDenoisedImage(redis::RedisClient& c, const std::string& id);
  std::optional<std::uint64_t> latestDenoisedImageSpp(redis::RedisClient& c, const std::string& id);
  // Stores a denoised image of a running job and announces it ("image" event, variant "denoised").
  void publishDenoised(redis::RedisClient& c, const std::string& id, const Image& image, std::uint64_t spp);

  // --- worker side ---
  // The next range for `consumer`: a stale claim first (priority order), then a new entry; blocks up to
  // `block` when there is none. Poisoned and trimmed entries are handled on the way.
  std::optional<RangeTask> claim(redis::RedisClient& c, const std::string& consumer, std::chrono::milliseconds block,
                                 ClaimStats* stats = nullptr);
  // Moves a queued job to running (first range) and counts redeliveries in `attempts`. Returns the
  // job's state after the call (nullopt: the job record is gone).
  std::optional<JobState> start(redis::RedisClient& c, const RangeTask& t);
  // Refreshes the claim (XCLAIM JUSTID on ourselves) iff it is still ours. False: it was taken over.
  bool heartbeat(redis::RedisClient& c, const RangeTask& t);
  // The film of samples [0, spp) of a whole-frame range from sample 0 that is still rendering, as the
  // job's preview: its image, progress (adaptive stats too) and a convergence point, with "progress" and
  // "image" events, while nothing is merged yet and no newer preview is stored. Any worker's such film is
  // the job's image at that spp (samples depend on their index only), so a range that was taken over
  // publishes nothing wrong. False when it published nothing.
  bool publishPreview(redis::RedisClient& c, const std::string& id, const Film& film, std::uint64_t spp);
  CommitResult commit(redis::RedisClient& c, const RangeTask& t, const std::string& film_bytes,
                      const Counters& counters);
  // The commit of one range of one tile (the tile's film is already in the spool): fenced like commit();
  // records the tile's new spp and its error statistics, issues the tile's next range, and writes the
  // tile's pixels into the job's preview image (`rgb`: the tile's means, row-major) — durably only for
  // the tile's last range, the intermediate ones bypass the AOF (they are a preview).
  CommitResult commitTile(redis::RedisClient& c, const RangeTask& t, const TileGrid& grid, double variance,
                          const std::vector<float>& rgb, const Counters& counters);
  // The tile grid of a tiled job (nullopt: the job is not tiled, or gone).
  std::optional<TileGrid> tileGrid(redis::RedisClient& c, const std::string& id);
  // The spool file of tile `tile` of job `id` holding samples [0, spp).
  std::string tileFilmPath(const std::string& id, int tile, std::uint64_t spp) const;
  std::string spoolDir(const std::string& id) const;
  // Acknowledges a claimed range without a result (its job ended).
  void drop(redis::RedisClient& c, const RangeTask& t);
  // Gives a range back after a render error: recorded in the job as last_error, and the entry is made
  // immediately reclaimable (its delivery count still counts towards max_deliveries).
  void release(redis::RedisClient& c, const RangeTask& t, const std::string& error);
  // Adds committed ranges to the film in range order and completes the job at its stop condition.
  MergeOutcome merge(redis::RedisClient& c, const std::string& id);
  // Issues ranges up to the job's window (after a merge; also done by sweep()).
  void issue(redis::RedisClient& c, const std::string& id);
  // Ends a queued or running job failed with `error` (no-op for a terminal job). True if it changed.
  bool fail(redis::RedisClient& c, const std::string& id, const std::string& error);
  // Housekeeping any worker may run (callers rate-limit it): merges and issues every running job
  // (their committer may have died between commit and merge), ends jobs whose time budget ran out,
  // recovers entries trimmed before they were ever delivered and forgets entries of ended jobs.
  void sweep(redis::RedisClient& c, ClaimStats* stats = nullptr);

  // Job state as seen by a rendering worker (heartbeat thread): whether to stop the range.
  struct Watch {
    bool stop = false;
    std::string reason;  // "cancelled", "ended", "budget", "gone"
  };
  Watch watch(redis::RedisClient& c, const std::string& id);

  // A Lua script body with the shared helpers (jk, now, event, cleanup, terminal, issue, owned) in
  // front; ARGV[1] must be the prefix and ARGV[2] the event stream cap.
  static std::string luaScript(const char* body);
  std::string evmax() const { return std::to_string(options_.events_maxlen); }

  // Raw image encoding of LiveImage in Redis (header + floats).
  static std::string encodeLiveImage(const Image& image);
  static Image decodeLiveImage(const std::string& bytes);
  // The lossless compressed form of a tile's final pixels (floats) that Redis keeps durably.
  static std::string encodeTilePixels(const std::vector<float>& rgb);
  static std::vector<float> decodeTilePixels(const std::string& packed);

private:
  bool handleStale(redis::RedisClient& c, const std::string& band, const std::string& consumer,
                   std::optional<RangeTask>& out, ClaimStats* stats);
  std::optional<RangeTask> readNew(redis::RedisClient& c, const std::string& band, const std::string& consumer);
  bool reissue(redis::RedisClient& c, const std::string& band, const std::string& entry);
  void poison(redis::RedisClient& c, const std::string& band, const std::string& entry, int deliveries);
  void cleanup(redis::RedisClient& c, const std::string& id);
  void sweepSpool(redis::RedisClient& c);
  // Writes the final tiles the preview image lacks (a restarted Redis) back into it from job:<id>:fin.
  void restoreFinalTiles(redis::RedisClient& c, const std::string& id);

  RedisQueueOptions options_;
  // The merged film of the last job this scheduler merged, with the record version it belongs to, so a
  // worker that merges consecutive ranges does not download the whole film each time.
  struct FilmCache {
    std::string job;
    long long version = -1;
    Film film;
  };
  std::mutex cache_mutex_;
  FilmCache cache_;
  // The last denoised image this scheduler made, so that a merge transaction that must be retried does
  // not denoise again.
  struct DenoiseCache {
    std::string job;
    std::uint64_t spp = 0;
    bool final = false;
    FarmDenoised result;
  };
  std::mutex denoise_mutex_;
  DenoiseCache denoise_cache_;
  // Whole-frame jobs get a denoised preview after a merge up to this many pixels (bigger frames would
  // spend seconds of the merging worker on each).
  static constexpr std::size_t kMaxFarmPreviewPixels = std::size_t(1) << 22;
};

// Parses a JobRecord from a job hash (HGETALL). Throws redis::RedisError on a malformed record.
JobRecord recordFromHash(const std::map<std::string, std::string>& h);

}  // namespace lucent::server
