#include "renderer/trace/Whitted.h"

#include "renderer/geometry/Frame.h"

namespace lucent {

WhittedTracer::WhittedTracer(const TraceContext& ctx)
    : ctx_(ctx),
      maxDepth_(ctx.scene.render.max_depth),
      shadows_(ctx.plan.has(Effect::Shadows)),
      direct_(ctx.plan.has(Effect::DirectLighting)),
      environment_(ctx.plan.has(Effect::Environment) && ctx.lights.hasEnvironment()),
      areaLights_(ctx.plan.has(Effect::AreaLights) && ctx.lights.hasAreaLights()),
      extras_(ctx) {
  // Delta lights from the light set (the same incidence, spot falloff included, as path mode's NEE);
  // the set drops black lights, which add nothing.
  for (std::size_t i = 0; i < ctx.lights.count(); ++i)
    if (ctx.lights.isDelta(i)) deltaLights_.push_back(i);
  for (const LightDesc& l : ctx.scene.lights)
    if (l.type == LightType::Environment) ambient_ += l.radiance;
}

Color WhittedTracer::Li(const Ray& ray, Sampler& sampler, Counters& counters) const {
  // One job-constant choice per camera sample; inside, the shadow-ray code is compiled in or out.
  if (extras_.any())
    return shadows_ ? trace<true, true>(ray, 0, sampler, counters) : trace<false, true>(ray, 0, sampler, counters);
  return shadows_ ? trace<true, false>(ray, 0, sampler, counters) : trace<false, false>(ray, 0, sampler, counters);
}

template <bool kShadows, bool kExtras>
Color WhittedTracer::direct(const Hit& hit, const Bsdf& bsdf, const Vec3& ng, bool opaque, const Vec3& woL, const Frame& frame,
                            Sampler& sampler, Counters& counters) const {
  Color L(0.f);
  auto addLight = [&](const Vec3& wi, float dist, const Color& E, bool castsShadows) {
    if (opaque && glm::dot(wi, ng) <= 0.f) return;  // a transmissive surface is lit from behind too
    const Vec3 wiL = frame.toLocal(wi);
    const Color f = bsdf.eval(woL, wiL) * std::fabs(wiL.z);
    if (f.x == 0.f && f.y == 0.f && f.z == 0.f) return;  // (a NaN goes on, to be counted)
    counters.add(Counters::light_samples);
    if (kShadows && castsShadows) {
      counters.add(Counters::shadow_rays);
      if (ctx_.geometry.occluded(spawnShadowRay(hit, wi, dist))) return;
    }
    L += f * E;
  };
  if (direct_) {
    for (const std::size_t l : deltaLights_)
      if (const std::optional<LightSample> ls = ctx_.lights.sampleDelta(l, hit.p))
        addLight(ls->wi, ls->dist, ls->Li, ls->castsShadows);
  }
  // Area lights: one light-set sample per shading point; delta and environment samples are ignored here
  // (handled exactly above and as ambient below), which keeps the area-light estimate unbiased.
  const float ul = sampler.get1D();
  const Vec2 ul2 = sampler.get2D();
  if (direct_ && areaLights_) {
    if (std::optional<LightSample> ls = ctx_.lights.sample(hit.p, ul, ul2)) {
      if (!ls->delta && std::isfinite(ls->dist) && ls->pdf > 0.f)
        addLight(ls->wi, ls->dist, (kExtras ? ls->Li * extras_.lightTexel(ctx_, *ls, counters) : ls->Li) / ls->pdf,
                 ls->castsShadows);
    }
  }
  if (environment_) {
    // Ambient: a constant environment reflected by the non-specular lobes, their directional albedo
    // (exact for an unoccluded constant environment: the microfacet tables' energy terms); the
    // specular lobes are traced.
    L += bsdf.albedo(woL, false) * ambient_;
  }
  return L;
}

template <bool kShadows, bool kExtras>
Color WhittedTracer::trace(const Ray& ray, int depth, Sampler& sampler, Counters& counters, bool intoClosed) const {
  const std::optional<Hit> hit = ctx_.geometry.intersect(ray);
  if (!hit) {
    if (intoClosed) counters.add(Counters::escaped_rays);
    return environment_ ? ctx_.lights.environment(ray.d) : Color(0.f);
  }
  // Emission leaves the front side only (CONTRACT §2).
  Color L = kExtras ? extras_.emitted(ctx_, *hit, -ray.d, counters) : ctx_.lights.emitted(hit->shape, hit->prim, hit->p, -ray.d);
  const Bsdf bsdf = kExtras ? extras_.bsdf(ctx_, *hit, counters)
                            : ctx_.materials.bsdf(hit->material, hit->uv, UvDerivatives{}, counters);
  const Vec3 wo = -ray.d;
  const auto [ng, ns, frame, opaque] = orientShadingFrame(bsdf, wo, hit->ng, kExtras ? extras_.normal(ctx_, *hit, counters) : hit->ns);
  const Vec3 woL = frame.toLocal(wo);

  if (bsdf.hasNonSpecular()) L += direct<kShadows, kExtras>(*hit, bsdf, ng, opaque, woL, frame, sampler, counters);
  if (!(bsdf.flags() & kBsdfSpecular) || depth + 1 > maxDepth_) return L;

  // Specular lobes: follow the reflected and (for dielectrics) the refracted ray, each weighted by its
  // share f |cos| (Fresnel for a dielectric, total internal reflection included).
  BsdfSample branches[2];
  const int nb = bsdf.specularBranches(woL, branches);
  for (int b = 0; b < nb; ++b) {
    const BsdfSample& bs = branches[b];
    const bool transmission = bs.isTransmission();
    const Color w = bs.f * std::fabs(bs.wi.z);
    if (w.x == 0.f && w.y == 0.f && w.z == 0.f) continue;
    counters.add(transmission ? Counters::refraction_events : Counters::specular_events);
    const Vec3 wi = frame.toWorld(bs.wi);
    if (opaque && glm::dot(wi, ng) <= 0.f) continue;
    counters.add(Counters::bounce_rays);
    L += w * trace<kShadows, kExtras>(spawnRay(*hit, wi), depth + 1, sampler, counters, glm::dot(hit->closedOutward, wi) < 0.f);
  }
  return L;
}

}  // namespace lucent
