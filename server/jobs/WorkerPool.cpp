#include "server/jobs/WorkerPool.h"

#include <signal.h>
#include <unistd.h>

#include <cstdlib>
#include <memory>
#include <optional>
#include <thread>

#include "renderer/core/Error.h"
#include "renderer/render/Render.h"
#include "server/jobs/ReportFormat.h"

namespace lucent::server {
using Clock = std::chrono::steady_clock;

namespace {
// The k x k box-filtered image of src (as Film::resolvePreviewInto shrinks the raw preview), into out.
void shrinkBy(const Image& src, int k, Image& out) {
  if (k <= 1) {
    out = src;
    return;
  }
  out.width = (src.width + k - 1) / k;
  out.height = (src.height + k - 1) / k;
  out.rgb.assign(3 * out.pixelCount(), 0.f);
  for (int by = 0; by < out.height; ++by)
    for (int bx = 0; bx < out.width; ++bx) {
      double acc[3] = {0, 0, 0};
      int count = 0;
      for (int y = by * k; y < std::min(src.height, (by + 1) * k); ++y)
        for (int x = bx * k; x < std::min(src.width, (bx + 1) * k); ++x, ++count)
          for (int c = 0; c < 3; ++c) acc[c] += src.rgb[3 * (std::size_t(y) * src.width + x) + c];
      for (int c = 0; c < 3; ++c) out.rgb[3 * (std::size_t(by) * out.width + bx) + c] = float(acc[c] / count);
    }
}
}  // namespace

WorkerPool::WorkerPool(JobQueue& queue, ResultStore& store, Metrics& metrics, Logger& log, WorkerOptions options)
    : queue_(queue), store_(store), metrics_(metrics), log_(log), options_(std::move(options)) {
  for (int i = 0; i < std::max(options_.workers, 0); ++i) threads_.emplace_back([this, i] { loop(i); });
}

WorkerPool::~WorkerPool() { stop(); }

void WorkerPool::stop() {
  // Workers claim nothing more; a running job ends its pass, checkpoints and stops (in onPass).
  shutdown_.requestStop();
  for (const auto deadline = Clock::now() + options_.drain_timeout; Clock::now() < deadline;) {
    {
      std::lock_guard lock(mutex_);
      if (running_.empty()) break;
    }
    std::this_thread::sleep_for(std::chrono::milliseconds(20));
  }
  {
    std::lock_guard lock(mutex_);
    for (auto& [id, token] : running_) token.requestStop();
  }
  for (auto& t : threads_)
    if (t.joinable()) t.join();
  threads_.clear();
}

void WorkerPool::cancelLocal(const std::string& id) {
  std::lock_guard lock(mutex_);
  auto it = running_.find(id);
  if (it != running_.end()) it->second.requestStop();
  else pendingCancels_.insert(id);  // the claim committed but the worker has not registered yet
}

StopToken WorkerPool::registerJob(const std::string& id) {
  std::lock_guard lock(mutex_);
  StopToken token;
  if (pendingCancels_.erase(id) || shutdown_.stopRequested()) token.requestStop();
  running_[id] = token;
  return token;
}

void WorkerPool::unregisterJob(const std::string& id) {
  std::lock_guard lock(mutex_);
  running_.erase(id);
  pendingCancels_.erase(id);
}

void WorkerPool::crashHook(const JobRecord& job) const {
  // Test-only (docs/api.md, "Persistence and restart"): a job whose scene contains the marker kills
  // this process the way the OOM killer or a crashing decoder would, so that tests can prove the
  // bounded attempts through real processes. Unset in production; never set it there.
  static const char* marker = std::getenv("LUCENT_TEST_CRASH_MARKER");
  if (marker && *marker && job.scene.find(marker) != std::string::npos) {
    log_.log(LogLevel::Error, "test_crash", {{"id", job.id}}, {{"attempt", job.attempts}});
    ::kill(::getpid(), SIGKILL);
  }
}

void WorkerPool::loop(int index) {
  const std::string worker = "worker-" + std::to_string(index);
  std::string claimError;  // logged once per change, not once per failed claim
  const auto pause = [&](std::chrono::milliseconds d) {
    for (auto end = Clock::now() + d; !shutdown_.stopRequested() && Clock::now() < end;)
      std::this_thread::sleep_for(std::chrono::milliseconds(50));
  };
  while (!shutdown_.stopRequested()) {
    bool trial = false;
    if (options_.storage && !options_.storage->admit(trial)) {
      pause(std::chrono::milliseconds(200));  // storage fails: wait for the next trial
      continue;
    }
    std::optional<JobRecord> job;
    try {
      job = queue_.claim(worker, std::chrono::milliseconds(500));
      if (!claimError.empty()) {
        log_.log(LogLevel::Info, "claim_recovered", {{"worker", worker}});
        claimError.clear();
      }
    } catch (const std::exception& e) {
      if (trial) options_.storage->trialEnded(false);
      // A StorageFailure was reported (and logged once) by the queue to StorageHealth.
      const bool reported = options_.storage && dynamic_cast<const StorageFailure*>(&e);
      if (!reported && claimError != e.what())
        log_.log(LogLevel::Error, "claim_failed", {{"worker", worker}, {"error", e.what()}});
      claimError = e.what();
      pause(std::chrono::milliseconds(500));
      continue;
    }
    if (!job) {
      if (trial) options_.storage->trialEnded(false);
      continue;
    }
    runJob(*job, worker);
    if (trial) options_.storage->trialEnded(true);
  }
}

void WorkerPool::runJob(const JobRecord& job, const std::string& worker) {
  const std::string& id = job.id;
  StopToken stop = registerJob(id);
  if (job.cancel_requested) stop.requestStop();
  metrics_.countTransition(JobState::Running);
  log_.log(LogLevel::Info, "job", {{"id", id}, {"state", "running"}, {"worker", worker}},
           {{"attempt", job.attempts}});

  std::vector<PassReport> prior;  // convergence before a resume
  std::unique_ptr<RenderSession> session;
  RenderReport report;
  std::string reportText = job.report, convergenceText = job.convergence;
  JobState final = JobState::Failed;
  std::string error, errorCode;
  bool released = false;
  std::optional<IoError> storageFailure;  // the images could not be stored: the job is given back
  try {
    auto desc = std::make_shared<SceneDesc>(parseScene(job.scene, options_.parse));
    crashHook(job);
    if (options_.threads_per_job > 0) desc->render.threads = options_.threads_per_job;
    session = std::make_unique<RenderSession>(std::shared_ptr<const SceneDesc>(desc), options_.parse.limits.max_job_memory);

    RenderOptions ro;
    if (auto cp = store_.loadCheckpoint(id);
        cp && cp->film.width() == session->film().width() && cp->film.height() == session->film().height()) {
      session->film() = std::move(cp->film);
      ro.start_spp = cp->spp;
      ro.start_seconds = cp->seconds;
      prior = parseConvergence(cp->convergence);
      log_.log(LogLevel::Info, "job_resumed", {{"id", id}}, {{"spp", double(cp->spp)}});
    }

    const double pixels = double(session->film().width()) * session->film().height();
    Clock::time_point lastPublish{}, lastCheckpoint = Clock::now(), lastRate = Clock::now();
    Clock::duration publishCost{}, checkpointCost{};
    std::uint64_t lastSpp = ro.start_spp, rateSpp = ro.start_spp;
    // Partial images: two buffers, reused while no reader (an HTTP encode) still holds the older one.
    std::shared_ptr<Image> images[2];
    int nextImage = 0;
    std::shared_ptr<Image> denoisedImages[2];  // the same for the denoised previews
    int nextDenoised = 0;
    std::uint64_t publishedDenoised = 0;
    std::string checkpointBytes;  // reused: the 1 MB pieces a checkpoint is written through
    bool checkpointFailed = false;  // logged once a job
    auto scaled = [&](std::chrono::milliseconds floor, Clock::duration cost) {
      return std::max<Clock::duration>(floor, std::chrono::duration_cast<Clock::duration>(cost * options_.overhead_factor));
    };
    auto onPass = [&](const Film& film, const RenderReport& r) {
      std::vector<PassReport> series = prior;
      series.insert(series.end(), r.passes.begin(), r.passes.end());
      if (r.spp > lastSpp) metrics_.addSamples(static_cast<std::uint64_t>((r.spp - lastSpp) * pixels));
      lastSpp = r.spp;
      auto now = Clock::now();
      if (now - lastRate >= std::chrono::seconds(1)) {
        metrics_.setSampleRate((r.spp - rateSpp) * pixels / std::chrono::duration<double>(now - lastRate).count());
        lastRate = now;
        rateSpp = r.spp;
      }
      // Throttle: a fast job must not resolve and announce an image per millisecond, nor a big one spend
      // more than ~1/overhead_factor of its time on it. The first pass is always published (time to
      // first image).
      if (lastPublish == Clock::time_point{} || now - lastPublish >= scaled(options_.publish_interval, publishCost)) {
        std::shared_ptr<Image>& img = images[nextImage];
        nextImage ^= 1;
        if (!img || img.use_count() > 1) img = std::make_shared<Image>();
        const int k = film.resolvePreviewInto(*img, options_.preview_pixels);
        queue_.publishProgress(id, reportJson(r, film.width(), film.height()), convergenceJson(series), img, r.spp);
        // A denoising job's newest denoised image (the preview filter's, or the final one after the
        // last pass), at the raw preview's size, once per image.
        const bool final = session->denoisedSpp() == r.spp;
        const Image& src = final ? session->denoisedImage() : session->previewImage();
        const std::uint64_t srcSpp = final ? session->denoisedSpp() : session->previewSpp();
        if (session->denoises() && srcSpp > publishedDenoised && src.width > 0) {
          std::shared_ptr<Image>& dimg = denoisedImages[nextDenoised];
          nextDenoised ^= 1;
          if (!dimg || dimg.use_count() > 1) dimg = std::make_shared<Image>();
          shrinkBy(src, k, *dimg);
          queue_.publishDenoised(id, dimg, srcSpp);
          publishedDenoised = srcSpp;
        }
        lastPublish = Clock::now();
        publishCost = lastPublish - now;
        now = lastPublish;
      }
      // A graceful stop: this pass is complete, so the film is a consistent checkpoint; save it and stop
      // before the next pass (the job is then released and resumes here).
      const bool draining = shutdown_.stopRequested() && !stop.stopRequested() && r.stop_reason.empty();
      if (draining || (now - lastCheckpoint >= scaled(options_.checkpoint_interval, checkpointCost) && !stop.stopRequested())) {
        try {
          store_.saveCheckpoint(id, r.spp, r.seconds, convergenceJson(series), film, checkpointBytes);
          if (options_.storage) options_.storage->succeeded(StorageArea::Checkpoints);
        } catch (const IoError& e) {
          // A missing checkpoint only costs a restart from an older one; the job itself is fine.
          if (options_.storage)
            options_.storage->failed(StorageArea::Checkpoints, std::string(storageErrorCode(e.errorNumber())), e.what());
          else if (!checkpointFailed)
            log_.log(LogLevel::Warn, "checkpoint_failed", {{"id", id}, {"error", e.what()}});
          checkpointFailed = true;
        } catch (const std::exception& e) {
          if (!checkpointFailed) log_.log(LogLevel::Warn, "checkpoint_failed", {{"id", id}, {"error", e.what()}});
          checkpointFailed = true;
        }
        lastCheckpoint = Clock::now();
        checkpointCost = lastCheckpoint - now;
      }
      if (draining) {
        log_.log(LogLevel::Info, "job_checkpointed", {{"id", id}, {"reason", "shutdown"}}, {{"spp", double(r.spp)}});
        stop.requestStop();
      }
    };
    try {
      report = render(*session, onPass, stop, ro);
    } catch (const Cancelled&) {
      report.stop_reason = "cancelled";
    }
    std::vector<PassReport> series = prior;
    series.insert(series.end(), report.passes.begin(), report.passes.end());
    reportText = reportJson(report, session->film().width(), session->film().height());
    convergenceText = convergenceJson(series);
    if (shutdown_.stopRequested() && report.stop_reason == "cancelled") {
      released = true;
    } else {
      final = report.stop_reason == "cancelled" ? JobState::Cancelled : JobState::Done;
      if (final == JobState::Cancelled) error = "cancelled by request";
      // Cancelled jobs keep their best-so-far image, like finished ones. Done means both images are
      // stored: a failed write gives the job back (or leaves a cancelled job without its image).
      const Image* denoised = session->denoisedSpp() > 0 ? &session->denoisedImage() : nullptr;
      try {
        try {
          store_.writeImages(id, session->film(), denoised);
        } catch (const IoError& e) {
          // The checkpoint holds less than the film in memory: on a full disk it yields its space to
          // the final images (a 1024x1024 film's checkpoint is larger than its PNG and EXR together).
          if (!e.noSpace() || !store_.hasCheckpoint(id)) throw;
          store_.removeCheckpoint(id);
          store_.writeImages(id, session->film(), denoised);
        }
        if (options_.storage) options_.storage->succeeded(StorageArea::Images);
      } catch (const IoError& e) {
        if (options_.storage)
          options_.storage->failed(StorageArea::Images, std::string(storageErrorCode(e.errorNumber())), e.what());
        if (final == JobState::Done) {
          storageFailure = e;
        } else {
          error += "; its image could not be stored: " + std::string(e.what());
          errorCode = std::string(storageErrorCode(e.errorNumber()));
        }
      }
    }
  } catch (const SceneError& e) {
    final = JobState::Failed;  // whatever was decided before the throw: never `done` without its images
    error = (e.pointer().empty() ? std::string() : e.pointer() + ": ") + e.what();
    // A file larger than its estimate said stopped at the budget: this job fails, nothing else.
    if (e.kind() == SceneError::Kind::OverMemoryBudget) errorCode = "over_memory_budget";
  } catch (const std::exception& e) {
    final = JobState::Failed;
    error = e.what();
  } catch (...) {
    final = JobState::Failed;
    error = "unknown error";
  }

  try {
    if (released) {
      queue_.release(id);
      log_.log(LogLevel::Info, "job", {{"id", id}, {"state", "queued"}, {"reason", "shutdown"}});
    } else if (storageFailure) {
      // Back to the queue with the coded error; its checkpoint stays for the retry.
      const std::string code(storageErrorCode(storageFailure->errorNumber()));
      queue_.retryLater(id, code,
                        "the images could not be stored (" + std::string(storageFailure->what()) +
                            "); the job runs again once storage works");
      metrics_.countTransition(JobState::Queued);
      log_.log(LogLevel::Warn, "job", {{"id", id}, {"state", "queued"}, {"reason", code}},
               {{"spp", double(report.spp)}, {"retries", double(job.retries + 1)}});
    } else {
      if (final == JobState::Failed && session && report.spp > 0) {
        try {
          store_.writeImages(id, session->film());
        } catch (...) {
        }
      }
      queue_.finish(id, final, error, reportText, convergenceText, errorCode);
      store_.removeCheckpoint(id);
      metrics_.countTransition(final);
      if (final != JobState::Failed) metrics_.observeRenderSeconds(report.seconds);
      std::vector<Logger::Field> fields = {{"id", id}, {"state", std::string(stateName(final))}};
      if (!error.empty()) fields.push_back({"error", error});
      if (!errorCode.empty()) fields.push_back({"error_code", errorCode});
      log_.log(final == JobState::Failed ? LogLevel::Warn : LogLevel::Info, "job", fields,
               {{"spp", double(report.spp)}, {"seconds", report.seconds}});
    }
  } catch (const std::exception& e) {
    log_.log(LogLevel::Error, "finish_failed", {{"id", id}, {"error", e.what()}});
  }
  unregisterJob(id);
}

}  // namespace lucent::server
