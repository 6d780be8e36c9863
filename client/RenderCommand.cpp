// `lucent render`: a local render through the same facade the server uses (CONTRACT §4).
#include <unistd.h>

#include <cmath>
#include <cstdio>
#include <fstream>
#include <memory>
#include <nlohmann/json.hpp>
#include <string>

#include "client/Commands.h"
#include "renderer/core/Error.h"
#include "renderer/core/Limits.h"
#include "renderer/core/MemoryBudget.h"
#include "renderer/core/Timer.h"
#include "renderer/denoise/FeatureLayers.h"
#include "renderer/image/ImageIO.h"
#include "renderer/render/MemoryEstimate.h"
#include "renderer/render/Render.h"
#include "renderer/render/ReportJson.h"
#include "renderer/scene/SceneParser.h"

namespace lucent::cli {

namespace {

// Command-line overrides are validated like the document's own values, with the pointer they override.
void applyOverrides(const RenderArgs& args, SceneDesc& scene) {
  RenderSettings& rs = scene.render;
  if (args.spp) {
    if (*args.spp < 1 || *args.spp > limits::kMaxSpp)
      throw SceneError("/render/spp", "must be an integer in [1, " + std::to_string(limits::kMaxSpp) + "], got " +
                                          std::to_string(*args.spp));
    rs.spp = *args.spp;
  }
  if (args.seconds) {
    if (!std::isfinite(*args.seconds) || *args.seconds <= 0 || *args.seconds > limits::kMaxSeconds)
      throw SceneError("/render/seconds", "must be a number in (0, " + std::to_string(limits::kMaxSeconds) + "]");
    // Like the document's own stop conditions: whichever of spp, seconds and target_error comes first.
    rs.seconds = *args.seconds;
  }
  if (args.adaptive) {
    if (!std::isfinite(*args.adaptive) || *args.adaptive < 0 || *args.adaptive > 10)
      throw SceneError("/render/adaptive/threshold", "must be a number in (0, 10] (0 turns adaptive sampling off)");
    if (*args.adaptive == 0) {
      rs.adaptive.reset();
    } else {
      if (!rs.adaptive) rs.adaptive = AdaptiveSettings{};
      rs.adaptive->threshold = *args.adaptive;
    }
  }
  if (args.adaptive_min_spp) {
    if (*args.adaptive_min_spp < 1 || *args.adaptive_min_spp > limits::kMaxSpp)
      throw SceneError("/render/adaptive/min_spp", "must be an integer in [1, " + std::to_string(limits::kMaxSpp) + "]");
    if (!rs.adaptive) throw SceneError("/render/adaptive/min_spp", "needs adaptive sampling (--adaptive or render.adaptive)");
    rs.adaptive->min_spp = *args.adaptive_min_spp;
  }
  if (args.mode) rs.mode = parseRenderMode(*args.mode);
  if (args.threads) {
    if (*args.threads < 0 || *args.threads > 4096)
      throw SceneError("/render/threads", "must be an integer in [0, 4096] (0 = all cores)");
    rs.threads = *args.threads;
  }
  if (args.plan == "full")
    rs.plan = PlanMode::Full;
  else if (args.plan == "auto")
    rs.plan = PlanMode::Auto;
  else
    throw SceneError("/render/plan", "must be one of auto, full");
  if (args.denoise) rs.denoise = true;
}

void drawProgress(const RenderReport& r) {
  constexpr int kWidth = 30;
  const int filled = static_cast<int>(std::lround(r.progress * kWidth));
  std::string bar(static_cast<std::size_t>(filled), '#');
  bar.resize(kWidth, ' ');
  const double err = r.passes.empty() ? NAN : r.passes.back().error;
  std::fprintf(stderr, "\r[%s] %3d%%  %llu spp  %.1fs", bar.c_str(), static_cast<int>(r.progress * 100.0),
               static_cast<unsigned long long>(r.spp), r.seconds);
  if (r.eta_seconds >= 0) std::fprintf(stderr, "  eta %.1fs", r.eta_seconds);
  if (std::isfinite(err)) std::fprintf(stderr, "  error %.4f", err);
  if (r.adaptive) std::fprintf(stderr, "  mean %.1f spp, %.0f%% converged", r.adaptive->stats.mean_spp, 100.0 * r.adaptive->stats.converged);
  const double denoised = r.passes.empty() ? -1 : r.passes.back().denoised_error;
  if (denoised >= 0 && std::isfinite(denoised)) std::fprintf(stderr, " (denoised %.4f)", denoised);
  std::fprintf(stderr, "   ");
  std::fflush(stderr);
}

}  // namespace

int runRender(const RenderArgs& args) {
  Timer parseTimer;
  SceneDesc desc = loadSceneFile(args.scene);
  applyOverrides(args, desc);
  // Reject a bad output name before spending any time rendering.
  const ImageFormat format = formatFromPath(args.output);
  const double parseSeconds = parseTimer.seconds();
  // Parts of imported files that Lucent ignored are said, like errors: pointer first.
  for (const SceneWarning& w : desc.warnings) std::fprintf(stderr, "warning: %s: %s\n", w.pointer.c_str(), w.message.c_str());

  // The memory budget, checked against the estimate before anything is loaded (textures by their
  // headers), then enforced while loading (a file larger than its header said stops at the budget).
  std::uint64_t budget = defaultJobMemoryBudget();
  if (args.max_job_memory) {
    const auto parsed = parseByteSize(*args.max_job_memory);
    if (!parsed) throw SceneError("", "--max-job-memory must be a byte count such as 1073741824, 512MiB or 2GiB");
    budget = *parsed;
  }
  const MemoryEstimate estimate = estimateMemory(desc);
  if (estimate.total() > budget)
    throw SceneError("", "over the memory budget: the render needs an estimated " + estimate.describe() +
                             ", more than its budget of " + formatBytes(budget) + " (--max-job-memory)",
                     SceneError::Kind::OverMemoryBudget);

  auto scene = std::make_shared<const SceneDesc>(std::move(desc));
  RenderSession session(scene, budget);
  const bool bar = !args.quiet && ::isatty(STDERR_FILENO);
  StopToken stop;
  RenderReport report = render(
      session, [&](const Film&, const RenderReport& r) { if (bar) drawProgress(r); }, stop);
  report.setup_seconds += parseSeconds;
  if (bar) std::fprintf(stderr, "\n");

  // Strip by strip: a whole-frame float image beside the film would add 12 bytes a pixel to the peak.
  // A denoised job writes the denoised image, its EXR with the raw colour and the feature layers.
  const Film& film = session.film();
  const Image& denoised = session.denoisedImage();
  if (session.denoises() && denoised.width == film.width() && denoised.height == film.height()) {
    writeImageAtomic(
        args.output, film.width(), film.height(),
        [&denoised](int y0, int y1, float* rgb) {
          std::copy(denoised.rgb.begin() + 3 * std::ptrdiff_t(y0) * denoised.width,
                    denoised.rgb.begin() + 3 * std::ptrdiff_t(y1) * denoised.width, rgb);
        },
        format, featureChannels(film, true));
  } else {
    writeImageAtomic(args.output, film.width(), film.height(),
                     [&film](int y0, int y1, float* rgb) { film.resolveRows(y0, y1, rgb); }, format,
                     featureChannels(film, false));
  }
  if (args.stats) {
    const std::string text = reportToJson(report).dump(2, ' ', false, nlohmann::json::error_handler_t::replace) + "\n";
    std::ofstream out(*args.stats, std::ios::binary | std::ios::trunc);
    if (!out || !(out << text) || !(out.flush())) throw Error("cannot write stats file " + *args.stats);
  }
  if (!args.quiet)
    std::fprintf(stderr, "lucent: wrote %s (%s, %llu spp, %.2f s render, %.2f s setup, stop: %s)\n", args.output.c_str(),
                 std::string(renderModeString(report.mode)).c_str(), static_cast<unsigned long long>(report.spp),
                 report.seconds, report.setup_seconds, report.stop_reason.c_str());
  return 0;
}

}  // namespace lucent::cli
