#pragma once
// The queue interface behind every handler and worker. Two implementations share it:
//   - EmbeddedQueue (this folder): an in-process queue over one SQLite table under --data; the default.
//   - a Redis queue (issue 9, `--queue redis://HOST:PORT`): jobs in a stream with a consumer group,
//     records in hashes, events over pub/sub, so that any API process serves any job.
// Handlers and workers only see JobQueue, so they do not know which one they use.
//
// Contract every implementation keeps (the HTTP tests check them through the API):
//   * submit() returns only once the job is durable: a 202 is sent after it, so kill -9 loses nothing.
//   * claim() hands each queued job to exactly one worker (highest priority first, FIFO within a
//     priority) and marks it running; a job whose worker died is handed out again (embedded: at restart;
//     Redis: after a visibility timeout), with `attempts` counting the claims.
//   * States only move queued -> running -> done|failed|cancelled (queued -> cancelled directly);
//     a terminal record never changes again.
//   * Events for one job are delivered in publish order; a subscriber gets no history (it reads the
//     record and latestImage() first, then subscribes — see Routes.cpp for the order that loses nothing).
//   * Every method is thread-safe. Methods throw QueueUnavailable when the backing store is unreachable
//     (the API answers 503), StorageFailure (StorageHealth.h) when its disk refuses a write (507), and
//     never block longer than their timeout.
//   * A worker-side write that fails for want of storage (finish, retryLater, release) is kept in memory
//     and retried until it lands (the record reads as its new state meanwhile), so no job stays
//     `running` without a worker; the queue also re-checks its running records now and then and gives
//     back any that no worker holds.
#include <chrono>
#include <cstdint>
#include <functional>
#include <map>
#include <memory>
#include <optional>
#include <stdexcept>
#include <string>
#include <vector>

#include "renderer/image/Film.h"
#include "server/api/Api.h"

namespace lucent::server {

// One job as stored. JSON-valued fields are JSON text so that records cross process boundaries (Redis
// hashes) unchanged; the HTTP layer merges them into the status document.
struct JobRecord {
  std::string id;                  // 16 hex digits, unguessable
  JobState state = JobState::Queued;
  int priority = 0;                // higher runs first
  std::string scene;               // the submitted document, verbatim
  std::string mode;                // resolved render mode name ("path", ...)
  std::string report;              // JSON object: {"progress": {...}, "error_estimate", "plan", "counters"}
  std::string convergence;         // JSON array: [{"spp", "seconds", "error"}, ...]
  std::string error;               // why it failed / was cancelled ("" otherwise); for a queued job, why
                                   // its last attempt was given back (with error_code)
  // The error's code when it has one (the API's "error_code"): "disk_full" | "io_error" (storage,
  // docs/api.md "Storage failures"), "over_memory_budget", "attempts_exhausted".
  std::string error_code;
  int retries = 0;                 // attempts given back after a storage failure (not counted in attempts)
  double created = 0, started = 0, finished = 0;  // unix seconds, 0 = not yet
  int attempts = 0;                // claims so far
  bool cancel_requested = false;   // DELETE arrived while running; the worker stops within a tile
};

// A server-sent event for one job. `type`: "progress" | "image" | "done" | "failed" | "cancelled";
// `data`: a JSON object (text).
struct JobEvent {
  std::string id;
  std::string type;
  std::string data;
};

// Which image of a denoising job (render.denoise): the film's means, or the denoised image.
enum class ImageVariant { Raw, Denoised };

// The latest accumulated (partial while running) image of a job.
struct LiveImage {
  std::uint64_t spp = 0;
  std::shared_ptr<const Image> image;
};

class QueueFull : public std::runtime_error {
public:
  explicit QueueFull(std::size_t limit)
      : std::runtime_error("the queue holds its maximum of " + std::to_string(limit) + " jobs"), limit_(limit) {}
  std::size_t limit() const { return limit_; }

private:
  std::size_t limit_;
};

class UnknownCursor : public std::runtime_error {
public:
  UnknownCursor() : std::runtime_error("the paging cursor names no job") {}
};

class QueueUnavailable : public std::runtime_error {
public:
  using std::runtime_error::runtime_error;
};

// The queue cannot run this (valid) scene as asked, e.g. the Redis farm and adaptive sampling with a
// time or error budget; `pointer` names the setting. The API answers 422 with it.
class QueueRefused : public std::runtime_error {
public:
  QueueRefused(std::string pointer, const std::string& message)
      : std::runtime_error(message), pointer_(std::move(pointer)) {}
  const std::string& pointer() const { return pointer_; }

private:
  std::string pointer_;
};

// Keeps a subscription alive; destroying it unsubscribes (after which the callback is never called).
class Subscription {
public:
  virtual ~Subscription() = default;
};

class JobQueue {
public:
  virtual ~JobQueue() = default;

  // --- API side -------------------------------------------------------------------------------------
  // Stores a new queued job (scene already validated by the caller) and returns its record once it is
  // durable. `initial_report` is the report JSON before any pass (target spp, plan). Throws QueueFull
  // when the number of queued jobs is at the configured bound.
  virtual JobRecord submit(const std::string& scene, int priority, const std::string& mode,
                           const std::string& initial_report) = 0;
  virtual std::optional<JobRecord> get(const std::string& id) = 0;
  // Newest first, at most `limit` records; with `before` (a job id), only jobs submitted before that one,
  // so a client pages by the last id it got and new submissions never shift its pages. Throws
  // UnknownCursor when `before` names no job. Implementations may omit `scene` (large) from listings.
  virtual std::vector<JobRecord> list(std::size_t limit, const std::string& before = {}) = 0;
  // Queued -> cancelled at once; running -> cancel_requested (the worker then ends it `cancelled`);
  // terminal: unchanged. Returns the record after the change, nullopt for an unknown id.
  virtual std::optional<JobRecord> cancel(const std::string& id) = 0;
  virtual std::size_t queuedCount() = 0;
  virtual std::map<JobState, std::size_t> countByState() = 0;

  // --- worker side ----------------------------------------------------------------------------------
  // Claims the next queued job (marks it running, attempts + 1), waiting up to `timeout`. nullopt on
  // timeout or after shutdown().
  virtual std::optional<JobRecord> claim(const std::string& worker, std::chrono::milliseconds timeout) = 0;
  // Called (on an unspecified thread) with the id of a running job whose cancel was requested, so the
  // worker rendering it can trip its StopToken. One handler per process; set before workers start.
  virtual void onCancelRequested(std::function<void(const std::string& id)> handler) = 0;
  // Progress of a running job: stores report/convergence (implementations may persist them lazily)
  // and publishes a "progress" event; with an image, also replaces the latest image and publishes
  // "image" with {"spp", "url"}.
  virtual void publishProgress(const std::string& id, const std::string& report, const std::string& convergence,
                               std::shared_ptr<const Image> image, std::uint64_t image_spp) = 0;
  // Gives a claimed job back without finishing it (graceful shutdown): running -> queued, the claim not
  // counted as an attempt. Its next worker resumes from the saved film checkpoint.
  virtual void release(const std::string& id) = 0;
  // Gives a claimed job back after a storage failure (its images could not be stored): running ->
  // queued with the coded error (`code`: disk_full | io_error), the claim not counted as an attempt,
  // `retries` + 1; a "progress" event with {"state": "queued", "error_code", "error"} tells watchers.
  // Its next worker resumes from the last stored checkpoint, if any (docs/api.md, "Storage failures").
  virtual void retryLater(const std::string& id, const std::string& code, const std::string& error) = 0;
  // Moves a running job to its terminal state durably and publishes the matching final event.
  virtual void finish(const std::string& id, JobState state, const std::string& error, const std::string& report,
                      const std::string& convergence, const std::string& error_code = std::string()) = 0;

  // Jobs that denoise: the latest denoised preview (or, in scale-out mode, the final denoised image),
  // kept beside the raw one of publishProgress; publishes "image" with {"spp", "url", "variant":
  // "denoised"}.
  virtual void publishDenoised(const std::string& id, std::shared_ptr<const Image> image, std::uint64_t spp) = 0;

  // --- streaming ------------------------------------------------------------------------------------
  virtual std::optional<LiveImage> latestImage(const std::string& id) = 0;
  // The latest denoised image (nullopt: none yet, or the job does not denoise).
  virtual std::optional<LiveImage> latestDenoisedImage(const std::string& id) = 0;
  virtual std::optional<std::uint64_t> latestDenoisedImageSpp(const std::string& id) {
    const std::optional<LiveImage> li = latestDenoisedImage(id);
    if (!li) return std::nullopt;
    return li->spp;
  }
  // The spp of what latestImage() would return, without its pixels (nullopt: no image).
  virtual std::optional<std::uint64_t> latestImageSpp(const std::string& id) {
    const std::optional<LiveImage> li = latestImage(id);
    if (!li) return std::nullopt;
    return li->spp;
  }
  // Events of one job, in publish order, from now on. The callback runs on the publisher's (or a
  // listener) thread: it must be short and never block (the SSE stream only queues the frame); it may
  // drop the Subscription from inside itself. A Redis implementation delivers from its pub/sub thread.
  virtual std::unique_ptr<Subscription> subscribe(const std::string& id,
                                                  std::function<void(const JobEvent&)> callback) = 0;

  // Storage failures that other processes of this queue report (the farm's workers: a full spool), one
  // line each, "<worker> <area> <code> <message>"; empty when there are none or the queue is this
  // process alone. /healthz and /metrics show them beside this process's own StorageHealth.
  virtual std::vector<std::string> remoteStorageFailures() { return {}; }

  // Wakes every claim() and makes later ones return nullopt at once.
  virtual void shutdown() = 0;
};

class StorageHealth;

struct EmbeddedQueueOptions {
  std::string database;          // SQLite file, e.g. <data>/jobs.sqlite
  std::size_t max_queued = 1000; // submit() past this throws QueueFull
  int max_attempts = 3;          // a job that was running in this many crashed processes ends failed
  // Running records are written to SQLite at most this often (the in-memory copy is always current).
  std::chrono::milliseconds persist_interval{2000};
  // Failed commits are reported here (and successful ones clear it); nullptr: not reported.
  StorageHealth* storage = nullptr;
  // How often writes kept in memory are retried and running records are re-checked.
  std::chrono::milliseconds maintenance_interval{1000};
};

// The embedded default. On construction it recovers: running jobs go back to queued (their worker
// resumes them from the last saved film), jobs that crashed max_attempts times end failed.
std::unique_ptr<JobQueue> makeEmbeddedQueue(const EmbeddedQueueOptions& options);

}  // namespace lucent::server
