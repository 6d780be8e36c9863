// The progressive scheduler: passes of growing size until a stop condition, with an honest report after
// every pass. Pass sizes 1, 1, 2, 4, 8, ... keep cumulative counts at powers of two (where the Sobol
// sampler's points form complete nets) and are capped so a pass takes about a second at most, which
// bounds how late a `seconds` or `target_error` stop and a cancel can land.
#include <algorithm>
#include <cmath>

#include "renderer/core/Timer.h"
#include "renderer/render/Render.h"

namespace lucent {

namespace {

constexpr double kMaxPassSeconds = 1.0;

}  // namespace

RenderReport render(RenderSession& session, const PassCallback& onPass, const StopToken& stop,
                    const RenderOptions& options) {
  const SceneDesc& scene = session.scene();
  const RenderSettings& rs = scene.render;
  RenderReport rep;
  rep.plan = session.plan();
  rep.warnings = session.scene().warnings;
  rep.mode = rep.plan.mode;
  rep.target_spp = static_cast<std::uint64_t>(std::max(0, rs.spp));
  rep.setup_seconds = session.setupSeconds();
  rep.counters = session.setupCounters();
  rep.accel_build_seconds = session.accelBuildSeconds();
  rep.accel_bytes = session.accelBytes();
  rep.spp = options.start_spp;
  rep.seconds = options.start_seconds;

  const Film& film = session.film();
  double firstError = -1;  // error after the first pass with an estimate (for target_error progress)
  std::uint64_t passIndex = 0;
  double secondsPerSpp = -1;  // measured in this session
  double sessionSeconds = 0;
  std::uint64_t sessionSpp = 0;
  double lastError = std::numeric_limits<double>::infinity();

  auto stopReached = [&]() -> const char* {
    if (rep.spp >= rep.target_spp) return "spp";
    if (rs.seconds && rep.seconds >= *rs.seconds) return "seconds";
    if (rs.target_error && std::isfinite(lastError) && lastError <= *rs.target_error) return "target_error";
    return nullptr;
  };

  for (;;) {
    if (const char* why = stopReached()) {
      rep.stop_reason = why;
      break;
    }
    if (stop.stopRequested()) {
      rep.stop_reason = "cancelled";
      break;
    }
    std::uint64_t n = passIndex == 0 ? 1 : std::max<std::uint64_t>(1, rep.spp);
    n = std::min(n, rep.target_spp - rep.spp);
    if (secondsPerSpp > 0) {
      const auto cap = [&](double seconds) {
        return static_cast<std::uint64_t>(std::max(1.0, std::floor(seconds / secondsPerSpp)));
      };
      n = std::min(n, cap(kMaxPassSeconds));
      if (rs.seconds) n = std::min(n, cap(*rs.seconds - rep.seconds));
    }
    if (rs.target_error && std::isfinite(lastError) && lastError > 0) {
      // Error ~ spp^-1/2: the spp that should reach the target; do not overshoot it by more than a pass.
      const double need = static_cast<double>(rep.spp) * sqr(static_cast<float>(lastError / *rs.target_error));
      if (need > static_cast<double>(rep.spp))
        n = std::min(n, static_cast<std::uint64_t>(std::max(1.0, std::ceil(need - static_cast<double>(rep.spp)))));
    }
    n = std::min<std::uint64_t>(n, 0xffffffffu);

    Timer timer;
    Counters c;
    const bool complete = session.renderSamples(rep.spp, static_cast<std::uint32_t>(n), stop, c);
    const double dt = timer.seconds();
    rep.counters += c;
    rep.seconds += dt;
    if (!complete) {
      // Part of the pass is in the film; every pixel's mean is still valid (pixels count their own
      // samples), but the pass does not count towards spp.
      rep.stop_reason = "cancelled";
      break;
    }
    ++passIndex;
    rep.spp += n;
    sessionSeconds += dt;
    sessionSpp += n;
    secondsPerSpp = sessionSeconds / static_cast<double>(sessionSpp);
    lastError = film.errorEstimate();
    rep.passes.push_back({rep.spp, rep.seconds, lastError});
    if (firstError < 0 && std::isfinite(lastError) && lastError > 0) firstError = lastError;

    // Progress and ETA for each stop condition that is set; the job ends at the first one reached, so
    // report the largest progress and the smallest ETA.
    double progress = rep.target_spp ? static_cast<double>(rep.spp) / static_cast<double>(rep.target_spp) : 1.0;
    double eta = static_cast<double>(rep.target_spp - std::min(rep.spp, rep.target_spp)) * secondsPerSpp;
    if (rs.seconds) {
      progress = std::max(progress, rep.seconds / std::max(1e-9, *rs.seconds));
      eta = std::min(eta, std::max(0.0, *rs.seconds - rep.seconds));
    }
    if (rs.target_error) {
      const double target = *rs.target_error;
      if (std::isfinite(lastError) && lastError <= target) {
        progress = 1.0;
        eta = 0.0;
      } else if (firstError > 0 && std::isfinite(lastError)) {
        const double denom = std::log(firstError / target);
        if (denom > 0) progress = std::max(progress, std::clamp(std::log(firstError / lastError) / denom, 0.0, 1.0));
        if (const std::optional<double> left = targetErrorEta(rep.passes, target, recentSecondsPerSpp(rep.passes, secondsPerSpp)))
          eta = std::min(eta, *left);
      }
    }
    // Never backwards: with stratified (Sobol) samples the estimate can rise a little after a pass that
    // leaves a partial power-of-two block (such a block is less well stratified than the full one), and
    // progress is how far the job has come.
    rep.progress = std::max(rep.progress, std::clamp(progress, 0.0, 1.0));
    rep.eta_seconds = std::isfinite(eta) ? eta : -1.0;
    if (const char* why = stopReached()) {
      rep.stop_reason = why;
      rep.progress = 1.0;
      rep.eta_seconds = 0.0;
    }
    if (onPass) onPass(film, rep);
    if (!rep.stop_reason.empty()) break;
  }
  if (rep.stop_reason.empty()) rep.stop_reason = "spp";
  return rep;
}

}  // namespace lucent
