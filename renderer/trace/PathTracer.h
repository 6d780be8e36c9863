#pragma once
// Unidirectional path tracing (pbrt-v4 PathIntegrator): one BSDF sample per bounce, next-event
// estimation with shadow rays, MIS with the power heuristic, Russian roulette after rr_depth bounces.
#include "renderer/trace/Integrator.h"

namespace lucent {

class PathTracer {
public:
  explicit PathTracer(const TraceContext& ctx);
  // Radiance along a camera ray for one sample. May return NaN/Inf only if a BSDF or light does; the
  // tile loop drops and counts those.
  Color Li(Ray ray, Sampler& sampler, Counters& counters) const {
    return (this->*li_)(ray, ctx_.geometry.intersect(ray), sampler, counters);
  }
  // The same for a camera ray whose closest hit the caller already found (renderTile traces camera rays
  // in packets, TraceScene::intersectPacket).
  Color LiFromHit(const Ray& ray, const std::optional<Hit>& first, Sampler& sampler, Counters& counters) const {
    return (this->*li_)(ray, first, sampler, counters);
  }

private:
  // The kernel specialised on the plan (issue 6): next-event estimation, shadow rays and the
  // environment are compile-time switches, so a skipped effect costs no branch and no setup. The
  // constructor picks the instantiation once per job.
  template <bool kNee, bool kShadows, bool kEnvironment>
  Color trace(Ray ray, const std::optional<Hit>& first, Sampler& sampler, Counters& counters) const;
  using TraceFn = Color (PathTracer::*)(Ray, const std::optional<Hit>&, Sampler&, Counters&) const;
  TraceFn li_ = nullptr;
  TraceContext ctx_;
  int maxDepth_;
  int rrDepth_;
  LightStrategy strategy_;
  bool direct_, shadows_, environment_, areaLights_, lightsEmpty_, singleLight_;
  SurfaceExtras extras_;
};

}  // namespace lucent
