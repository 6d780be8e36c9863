#include "server/jobs/WorkerPool.h"

#include <memory>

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
  shutdown_.requestStop();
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

void WorkerPool::loop(int index) {
  const std::string worker = "worker-" + std::to_string(index);
  while (!shutdown_.stopRequested()) {
    std::optional<JobRecord> job;
    try {
      job = queue_.claim(worker, std::chrono::milliseconds(500));
    } catch (const std::exception& e) {
      log_.log(LogLevel::Error, "claim_failed", {{"worker", worker}, {"error", e.what()}});
      std::this_thread::sleep_for(std::chrono::milliseconds(500));
      continue;
    }
    if (!job) continue;
    runJob(*job, worker);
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
  std::string error;
  bool released = false;
  try {
    auto desc = std::make_shared<SceneDesc>(parseScene(job.scene, options_.parse));
    if (options_.threads_per_job > 0) desc->render.threads = options_.threads_per_job;
    session = std::make_unique<RenderSession>(std::shared_ptr<const SceneDesc>(desc));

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
      if (now - lastCheckpoint >= scaled(options_.checkpoint_interval, checkpointCost) && !stop.stopRequested()) {
        try {
          store_.saveCheckpoint(id, r.spp, r.seconds, convergenceJson(series), film, checkpointBytes);
        } catch (const std::exception& e) {
          // A missing checkpoint only costs a restart from zero; the job itself is fine.
          log_.log(LogLevel::Warn, "checkpoint_failed", {{"id", id}, {"error", e.what()}});
        }
        lastCheckpoint = Clock::now();
        checkpointCost = lastCheckpoint - now;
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
      // Cancelled jobs keep their best-so-far image, like finished ones.
      if (report.spp > 0 || session->film().width() > 0)
        store_.writeImages(id, session->film(), session->denoisedSpp() > 0 ? &session->denoisedImage() : nullptr);
    }
  } catch (const SceneError& e) {
    error = (e.pointer().empty() ? std::string() : e.pointer() + ": ") + e.what();
  } catch (const std::exception& e) {
    error = e.what();
  } catch (...) {
    error = "unknown error";
  }

  try {
    if (released) {
      queue_.release(id);
      log_.log(LogLevel::Info, "job", {{"id", id}, {"state", "queued"}, {"reason", "shutdown"}});
    } else {
      if (final == JobState::Failed && session && report.spp > 0) {
        try {
          store_.writeImages(id, session->film());
        } catch (...) {
        }
      }
      queue_.finish(id, final, error, reportText, convergenceText);
      store_.removeCheckpoint(id);
      metrics_.countTransition(final);
      if (final != JobState::Failed) metrics_.observeRenderSeconds(report.seconds);
      std::vector<Logger::Field> fields = {{"id", id}, {"state", std::string(stateName(final))}};
      if (!error.empty()) fields.push_back({"error", error});
      log_.log(final == JobState::Failed ? LogLevel::Warn : LogLevel::Info, "job", fields,
               {{"spp", double(report.spp)}, {"seconds", report.seconds}});
    }
  } catch (const std::exception& e) {
    log_.log(LogLevel::Error, "finish_failed", {{"id", id}, {"error", e.what()}});
  }
  unregisterJob(id);
}

}  // namespace lucent::server
