#pragma once
// The denoiser's guides (renderer/denoise): for a camera sample, what it sees at its first non-specular
// surface. Apart from the radiance kernels on purpose: it follows mirrors and glass with rays of its
// own (one choice per dielectric, by Fresnel, from a hash of the sample, never from the kernel's
// sampler), so the path kernels do not change and jobs that do not denoise pay nothing. A camera hit
// on a diffuse or glossy surface (the common case) costs one BSDF lookup and no ray.
#include <cstdint>
#include <optional>

#include "renderer/image/Film.h"
#include "renderer/trace/Integrator.h"

namespace lucent {

class FeatureTracer {
public:
  explicit FeatureTracer(const TraceContext& ctx);
  // Features of the camera sample along `ray`, whose closest hit is `first` (already traced). `key`
  // makes the dielectric choices of one (pixel, sample) repeatable.
  FeatureSample sample(const Ray& ray, const std::optional<Hit>& first, std::uint64_t key, Counters& counters) const;
  // The same, tracing the camera ray itself (kernels without packet camera rays: Whitted).
  FeatureSample sample(const Ray& ray, std::uint64_t key, Counters& counters) const {
    counters.add(Counters::feature_rays);
    return sample(ray, ctx_.geometry.intersect(ray), key, counters);
  }

private:
  TraceContext ctx_;
  SurfaceExtras extras_;
  int maxChain_;  // specular bounces followed at most
};

}  // namespace lucent
