#include "server/jobs/JobService.h"

#include <chrono>
#include <cmath>
#include <fstream>
#include <nlohmann/json.hpp>
#include <unistd.h>

#include "renderer/core/Error.h"
#include "renderer/core/MemoryBudget.h"
#include "renderer/render/MemoryEstimate.h"
#include "renderer/render/Render.h"
#include "server/jobs/ReportFormat.h"
#include "server/jobs/StorageHealth.h"

namespace lucent::server {
using nlohmann::json;

namespace {
// Resident set size in bytes (Linux), 0 if unknown. The probe reports the growth across scene
// preparation: an honest upper bound of the BVH's memory, since other threads may allocate too.
std::size_t residentBytes() {
  std::ifstream statm("/proc/self/statm");
  std::size_t pages = 0, resident = 0;
  if (!(statm >> pages >> resident)) return 0;
  return resident * static_cast<std::size_t>(::sysconf(_SC_PAGESIZE));
}
}  // namespace

JobService::JobService(JobQueue& queue, std::filesystem::path assets, ServiceLimits limits)
    : queue_(queue), limits_(limits) {
  parse_.base_dir = std::move(assets);
  parse_.limits = limits_.parse;
  parse_.limits.max_bytes = std::min(parse_.limits.max_bytes, limits_.max_body);
}

SceneDesc JobService::validateScene(std::string_view body, bool loadAssets) const {
  if (body.size() > limits_.max_body)
    throw ApiError(413, "too_large", "request body exceeds " + std::to_string(limits_.max_body) + " bytes");
  // Depth first, before any parser sees the text: a 100k-deep document must cost one scan, not a stack.
  const int maxDepth = limits_.parse.max_depth_json;
  if (jsonNestingDepth(body, maxDepth) > maxDepth)
    throw ApiError(400, "malformed", "JSON nesting deeper than " + std::to_string(maxDepth), std::string());
  ParseOptions opts = parse_;
  opts.load_assets = loadAssets;
  try {
    SceneDesc desc = parseScene(body, opts);
    // The budget before anything is loaded: the textures by their headers, the rest from the document.
    if (loadAssets && limits_.parse.max_job_memory > 0) {
      const MemoryEstimate estimate = estimateMemory(desc);
      if (estimate.total() > limits_.parse.max_job_memory)
        throw SceneError("", "over the memory budget: the job needs an estimated " + estimate.describe() +
                                 ", more than the budget of " + formatBytes(limits_.parse.max_job_memory) +
                                 " one job may use (--max-job-memory)",
                         SceneError::Kind::OverMemoryBudget);
    }
    return desc;
  } catch (const SceneError& e) {
    switch (e.kind()) {
      case SceneError::Kind::Malformed: throw ApiError(400, "malformed", e.what(), e.pointer());
      case SceneError::Kind::TooLarge: throw ApiError(413, "too_large", e.what(), e.pointer());
      case SceneError::Kind::MissingAssets:
        throw ApiError(424, "missing_assets", e.what(), e.pointer()).withMissing(e.missing());
      case SceneError::Kind::OverMemoryBudget: throw ApiError(422, "over_memory_budget", e.what(), e.pointer());
      case SceneError::Kind::Invalid: break;
    }
    throw ApiError(422, "invalid_scene", e.what(), e.pointer());
  }
}

JobRecord JobService::submit(std::string_view body, std::optional<int> priority) {
  SceneDesc desc = validateScene(body, /*loadAssets=*/true);
  Plan p = plan(desc, desc.render);
  try {
    return queue_.submit(std::string(body), priority.value_or(0), std::string(renderModeName(p.mode)),
                         initialReportJson(desc, p));
  } catch (const QueueFull& e) {
    throw ApiError(503, "queue_full", e.what()).withRetryAfter(5);
  } catch (const QueueUnavailable& e) {
    throw ApiError(503, "unavailable", e.what()).withRetryAfter(2);
  } catch (const StorageFailure& e) {
    // The job database's disk refused the commit: nothing was accepted (docs/api.md, "Storage failures").
    throw ApiError(507, e.code(), "the job could not be stored: " + std::string(e.what())).withRetryAfter(10);
  }
}

std::string JobService::probe(std::string_view body) {
  std::unique_lock lock(probeMutex_, std::try_to_lock);
  if (!lock.owns_lock()) throw ApiError(503, "busy", "another validation is running").withRetryAfter(1);
  SceneDesc desc = validateScene(body, true);
  const RenderSettings settings = desc.render;
  const std::size_t triangles = desc.triangleCount();
  const std::size_t rssBefore = residentBytes();
  const MemoryEstimate estimate = estimateMemory(desc);
  auto shared = std::make_shared<const SceneDesc>(std::move(desc));
  auto t0 = std::chrono::steady_clock::now();
  RenderSession session(shared, limits_.parse.max_job_memory);
  double prepare = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  const std::size_t rssAfter = residentBytes();

  Counters counters;
  StopToken stop;
  auto t1 = std::chrono::steady_clock::now();
  session.renderSamples(0, 1, stop, counters);
  double pass = std::chrono::duration<double>(std::chrono::steady_clock::now() - t1).count();
  double err1 = session.film().errorEstimate();

  // ETA to the requested stop: spp passes at the 1-spp rate; error falls as 1/sqrt(spp), so a
  // target_error needs (err1 / target)^2 samples; a time budget caps both.
  double eta = pass * double(settings.spp);
  if (settings.target_error && *settings.target_error > 0 && std::isfinite(err1) && err1 > 0)
    eta = std::min(eta, pass * std::pow(err1 / *settings.target_error, 2.0));
  if (settings.seconds) eta = std::min(eta, *settings.seconds);

  json j = {{"valid", true},
            {"mode", std::string(renderModeName(session.plan().mode))},
            {"width", shared->film.width},
            {"height", shared->film.height},
            {"triangles", triangles},
            {"shapes", shared->shapes.size()},
            {"bvh_build_seconds", session.setupSeconds() > 0 ? session.setupSeconds() : prepare},
            {"bvh_memory_bytes", rssAfter > rssBefore ? rssAfter - rssBefore : 0},
            {"one_spp_seconds", pass},
            {"one_spp_error", std::isfinite(err1) ? json(err1) : json(nullptr)},
            {"target_spp", settings.spp},
            {"eta_seconds", eta},
            {"memory_estimate_bytes", estimate.total()},
            {"memory_budget_bytes", limits_.parse.max_job_memory},
            {"memory", {{"film", estimate.film},
                        {"geometry", estimate.geometry},
                        {"accel", estimate.accel},
                        {"textures", estimate.textures},
                        {"features", estimate.features},
                        {"working", estimate.working}}}};
  json effects = json::array();
  for (Effect e : session.plan().effects()) effects.push_back(std::string(effectName(e)));
  j["plan"] = {{"effects", effects}};
  return j.dump();
}

}  // namespace lucent::server
