#pragma once
// Whitted-style recursive ray tracing: direct light with shadow rays at every hit (point, spot and
// directional lights exactly, each area light by one sampled point per sample, the environment as
// ambient: the non-specular lobes' directional albedo times L_env), mirror reflection and Fresnel-weighted
// refraction with total internal reflection (Bsdf::specularBranches) recursed to max_depth. Rough
// materials are shaded directly with their BSDF (the path tracer's), never recursed. Antialiasing and area-light softness come from the progressive passes.
#include <vector>

#include "renderer/geometry/Frame.h"
#include "renderer/trace/Integrator.h"

namespace lucent {

class WhittedTracer {
public:
  explicit WhittedTracer(const TraceContext& ctx);
  Color Li(const Ray& ray, Sampler& sampler, Counters& counters) const;

private:
  // Specialised on the plan (issue 6): without shadows no shadow ray is set up or tested.
  // intoClosed: `ray` left a closed shape into its interior (a miss is then an escape through a crack).
  // kExtras: normal maps, vertex colours or emissive textures (SurfaceExtras).
  template <bool kShadows, bool kExtras>
  Color trace(const Ray& ray, int depth, Sampler& sampler, Counters& counters, bool intoClosed = false) const;
  template <bool kShadows, bool kExtras>
  Color direct(const Hit& hit, const Bsdf& bsdf, const Vec3& ng, bool opaque, const Vec3& woL, const Frame& frame,
               Sampler& sampler, Counters& counters) const;

  TraceContext ctx_;
  int maxDepth_;
  bool shadows_, direct_, environment_, areaLights_;
  std::vector<std::size_t> deltaLights_;  // indices into ctx_.lights
  Color ambient_{0.f};
  SurfaceExtras extras_;
};

}  // namespace lucent
