#include "renderer/render/Eta.h"

#include <algorithm>
#include <cmath>

namespace lucent {

namespace {

bool powerOfTwo(std::uint64_t n) { return n && !(n & (n - 1)); }

}  // namespace

// The film re-measures its error at every power-of-two spp (complete nets) and extrapolates between
// them by its own model, so the trend is read from those passes alone: the exponent of the last
// doubling (from 4 spp on: the 2-spp estimate is too noisy). That local exponent is noisy and
// transient in both directions, and the Monte Carlo rate 1/2 is where both samplers head: Sobol's
// stratified part fades, and the independent sampler's estimate, which first misses the rare bright
// paths and falls more slowly than spp^-1/2 (materials 64^2: -0.35 from 16 to 64 spp, -0.43 at 512),
// recovers as they turn up. So the forecast takes the exponent halfway from the local one to 1/2.
// Recorded jobs (tests/bench/eta, 14 jobs: four scenes, both samplers), final spp predicted at a
// quarter of the job: 9 % mean absolute error on the jobs the rule was chosen on and 8-9 % on another
// seed's; the local exponent as it is gave 12 %, 1/2 alone 14 %, issue 15's rule (the last six
// passes' fit against log time, floor 0.55) 17-21 %, mostly early.
std::optional<double> targetErrorEta(const std::vector<PassReport>& passes, double target, double secondsPerSpp) {
  if (passes.empty() || !(target > 0)) return std::nullopt;
  const PassReport& last = passes.back();
  if (!std::isfinite(last.error) || !(last.error > 0)) return std::nullopt;
  if (last.error <= target) return 0.0;
  const PassReport* newer = nullptr;
  const PassReport* older = nullptr;
  for (auto it = passes.rbegin(); it != passes.rend() && !older; ++it) {
    if (!powerOfTwo(it->spp) || it->spp < 4 || !std::isfinite(it->error) || !(it->error > 0)) continue;
    if (!newer) newer = &*it;
    else if (it->spp < newer->spp) older = &*it;
  }
  if (!older) return std::nullopt;
  const double local = std::log(older->error / newer->error) / std::log(double(newer->spp) / double(older->spp));
  if (!(local > 0.05)) return std::nullopt;  // not converging (yet): no prediction
  const double exponent = std::clamp(0.5 + 0.5 * (local - 0.5), 0.3, 1.0);
  const double sppTarget = static_cast<double>(last.spp) * std::pow(last.error / target, 1.0 / exponent);
  return std::max(0.0, (sppTarget - static_cast<double>(last.spp)) * secondsPerSpp);
}

double recentSecondsPerSpp(const std::vector<PassReport>& passes, double fallback) {
  if (passes.size() < 2) return fallback;
  const PassReport& last = passes.back();
  for (auto it = passes.rbegin() + 1; it != passes.rend(); ++it)
    if (2 * it->spp <= last.spp) {
      const double ds = last.seconds - it->seconds;
      return ds > 0 ? ds / static_cast<double>(last.spp - it->spp) : fallback;
    }
  return fallback;
}

}  // namespace lucent
