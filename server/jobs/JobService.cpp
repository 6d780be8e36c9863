#include "server/jobs/JobService.h"

#include <chrono>
#include <cmath>
#include <fstream>
#include <limits>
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

JobService::JobService(JobQueue& queue, std::filesystem::path assets, ServiceLimits limits, BlobStore* blobs)
    : queue_(queue), limits_(limits), blobs_(blobs) {
  parse_.base_dir = std::move(assets);
  parse_.limits = limits_.parse;
  parse_.limits.max_bytes = std::min(parse_.limits.max_bytes, limits_.max_body);
  if (blobs_) {
    // A blob a scene resolves is in use: its age for the garbage collection starts again.
    parse_.blob_path = [blobs](std::string_view digest) -> std::optional<std::filesystem::path> {
      auto path = blobs->path(digest);
      if (path) blobs->touch(digest);
      return path;
    };
  }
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
  std::shared_lock lock(submitMutex_);
  const SceneDesc desc = validateScene(body, /*loadAssets=*/true);
  return enqueue(body, desc, priority);
}

JobRecord JobService::submitGlb(const std::string& digest, const GlbJobSettings& settings,
                                std::optional<int> priority) {
  std::shared_lock lock(submitMutex_);
  const auto file = blobs_ ? blobs_->path(digest) : std::nullopt;
  if (!file)
    throw ApiError(424, "missing_assets", "the uploaded GLB is no longer stored", std::string("/assets"))
        .withMissing({kGlbAssetName});
  GlbView view;
  try {
    view.gltf_camera = glbFirstCamera(*file);
  } catch (const SceneError& e) {
    throw ApiError(422, "invalid_scene", e.what(), e.pointer());
  }
  // The first parse: the file's own camera (or a stand-in), no lights of ours. It imports the file in
  // full, so every error of the GLB is reported here with its pointer.
  const std::string first = glbSceneJson(digest, settings, view);
  const SceneDesc probe = validateScene(first, /*loadAssets=*/true);
  const bool fileLights = !probe.lights.empty();
  if (view.gltf_camera && fileLights) return enqueue(first, probe, priority);
  if (!view.gltf_camera) {
    Vec3 lo(std::numeric_limits<float>::max()), hi(-std::numeric_limits<float>::max());
    for (const ShapeDesc& s : probe.shapes)
      for (const Vec3& p : s.mesh.positions) {
        lo = glm::min(lo, p);
        hi = glm::max(hi, p);
      }
    if (!(lo.x <= hi.x))
      throw ApiError(422, "invalid_scene", "the file has no camera and no triangles to frame one on",
                     std::string("/shapes/0/file"));
    const GlbView framed = framingView(lo, hi, double(settings.width) / double(settings.height));
    view.position = framed.position;
    view.look_at = framed.look_at;
    view.fov_y = framed.fov_y;
  }
  view.default_lights = !fileLights;
  const std::string scene = glbSceneJson(digest, settings, view);
  return enqueue(scene, validateScene(scene, /*loadAssets=*/true), priority);
}

JobRecord JobService::enqueue(std::string_view body, const SceneDesc& desc, std::optional<int> priority) {
  Plan p = plan(desc, desc.render);
  try {
    return queue_.submit(std::string(body), priority.value_or(0), std::string(renderModeName(p.mode)),
                         initialReportJson(desc, p));
  } catch (const QueueFull& e) {
    throw ApiError(503, "queue_full", e.what()).withRetryAfter(5);
  } catch (const QueueUnavailable& e) {
    throw ApiError(503, "unavailable", e.what()).withRetryAfter(2);
  } catch (const QueueRefused& e) {
    throw ApiError(422, "invalid_scene", e.what(), e.pointer());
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

  // Two 1-spp passes: the film's error estimate needs two samples a pixel (its halves), and the second
  // pass, with the threads and caches warm, is the rate the job's passes run at.
  Counters counters;
  StopToken stop;
  double pass = 0;
  for (std::uint64_t s = 0; s < 2; ++s) {
    const auto t1 = std::chrono::steady_clock::now();
    session.renderSamples(s, 1, stop, counters);
    pass = std::chrono::duration<double>(std::chrono::steady_clock::now() - t1).count();
  }
  // The relative error of a 1-spp image, from the 2-spp estimate (error falls as 1/sqrt(spp)).
  const double err1 = session.film().errorEstimate() * std::sqrt(2.0);

  // ETA to the requested stop: spp passes at the 1-spp rate; a target_error needs (err1 / target)^2
  // samples; a time budget caps both.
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
  return j.dump(-1, ' ', false, json::error_handler_t::replace);
}

}  // namespace lucent::server
