#pragma once
// Unidirectional path tracing (pbrt-v4 PathIntegrator): one BSDF sample per bounce, next-event
// estimation with shadow rays, MIS with the power heuristic, Russian roulette after rr_depth bounces.
//
// Paths are traced in lockstep, a packet of up to kPacket paths at a time (issue 29): every path of the
// packet takes its step at depth d (emission, light sample, BSDF sample), then the packet's shadow rays
// of depth d are traced together, then its bounce rays. Each path is still a pure function of its own
// camera ray and sampler: the steps are the scalar kernel's, in the same order for every path, and a
// lane's ray query depends on that lane's ray alone (TraceScene's packet queries), so neither the
// packet's composition nor its size changes any path's radiance. Lockstep is what lets the ray queries
// go to Embree's packet kernels and the per-step work be batched across paths.
#include "renderer/trace/Integrator.h"

namespace lucent {

class PathTracer {
public:
  static constexpr int kPacket = TraceScene::kPacketSize;

  explicit PathTracer(const TraceContext& ctx);
  // Radiance along n <= kPacket camera rays, one sample each, samplers[i] started at ray i's (pixel,
  // sample index). L[i] may be NaN/Inf only if a BSDF or light makes it so; the tile loop drops and
  // counts those.
  void LiPacket(const Ray* rays, Sampler* samplers, int n, Color* L, Counters& counters) const {
    (this->*li_)(rays, samplers, n, L, counters);
  }
  // One path: a packet of one, so that it gives exactly the radiance it has in any packet.
  Color Li(const Ray& ray, Sampler& sampler, Counters& counters) const {
    Color L;
    LiPacket(&ray, &sampler, 1, &L, counters);
    return L;
  }

private:
  // A path's state between its steps.
  struct PathState {
    Color L{0.f}, beta{1.f};
    Color nee{0.f};          // this step's light sample, added to L if its shadow ray is unoccluded
    Vec3 prevP{0.f};         // the vertex the current ray left from
    Vec3 prevN{0.f};         // its shading normal on the side shaded (the environment is sampled about it)
    float prevPdf = 0.f;     // solid-angle pdf of the BSDF sample that produced the current ray
    float etaScale = 1.f;    // radiance scaling by refraction, undone for the roulette decision
    bool specularBounce = false;
    bool intoClosed = false;  // the current ray left a closed shape into its interior: it must hit something
  };
  // What a step leaves for the packet's shadow and bounce queries.
  struct StepResult {
    bool shadow = false;    // `shadowRay` is to be traced; if unoccluded, state.nee counts
    bool next = false;      // the path goes on along `ray`
  };

  // The kernel specialised on the plan (issue 6): next-event estimation, shadow rays and the
  // environment are compile-time switches, so a skipped effect costs no branch and no setup. The
  // constructor picks the instantiation once per job.
  template <bool kNee, bool kShadows, bool kEnvironment>
  void tracePacket(const Ray* cameraRays, Sampler* samplers, int n, Color* L, Counters& counters) const;
  // One path's step at `depth`: `ray` is the ray that found `hit` (nullopt: a miss); on return it is the
  // next ray when result.next. drawn: the step's light and BSDF pairs, drawn by the packet (Sobol), or
  // null to draw them here.
  template <bool kNee, bool kShadows, bool kEnvironment>
  [[gnu::flatten]] StepResult step(PathState& state, Ray& ray, const std::optional<Hit>& hit, int depth,
                                   Sampler& sampler, const Vec2* drawn, Ray& shadowRay, Counters& counters) const;
  using TraceFn = void (PathTracer::*)(const Ray*, Sampler*, int, Color*, Counters&) const;
  TraceFn li_ = nullptr;
  TraceContext ctx_;
  int maxDepth_;
  int rrDepth_;
  LightStrategy strategy_;
  bool direct_, shadows_, environment_, areaLights_, lightsEmpty_, singleLight_;
  bool sobol_;  // the packet draws each step's Sobol pairs at once (Sampler::sobolPairs)
  SurfaceExtras extras_;
};

}  // namespace lucent
