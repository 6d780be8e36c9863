#include "renderer/trace/PathTracer.h"

#include "renderer/geometry/Frame.h"

namespace lucent {

PathTracer::PathTracer(const TraceContext& ctx)
    : ctx_(ctx),
      maxDepth_(ctx.plan.has(Effect::Indirect) ? ctx.scene.render.max_depth : std::min(1, ctx.scene.render.max_depth)),
      rrDepth_(ctx.scene.render.rr_depth),
      strategy_(ctx.scene.render.light_sampling),
      direct_(ctx.plan.has(Effect::DirectLighting)),
      shadows_(ctx.plan.has(Effect::Shadows)),
      environment_(ctx.plan.has(Effect::Environment) && ctx.lights.hasEnvironment()),
      areaLights_(ctx.plan.has(Effect::AreaLights)),
      lightsEmpty_(ctx.lights.empty()),
      singleLight_(ctx.lights.count() == 1),
      sobol_(ctx.scene.render.sampler == SamplerType::Sobol),
      extras_(ctx) {
  // Neither direct nor indirect light (a black scene, or no light): surfaces show only their emission,
  // so the path ends at the first hit and no BSDF is even built.
  if (!ctx.plan.has(Effect::DirectLighting) && !ctx.plan.has(Effect::Indirect)) maxDepth_ = 0;
  const bool nee = direct_ && !lightsEmpty_;
  static constexpr TraceFn table[2][2][2] = {
      {{&PathTracer::tracePacket<false, false, false>, &PathTracer::tracePacket<false, false, true>},
       {&PathTracer::tracePacket<false, true, false>, &PathTracer::tracePacket<false, true, true>}},
      {{&PathTracer::tracePacket<true, false, false>, &PathTracer::tracePacket<true, false, true>},
       {&PathTracer::tracePacket<true, true, false>, &PathTracer::tracePacket<true, true, true>}}};
  li_ = table[nee][shadows_][environment_];
}

template <bool kNee, bool kShadows, bool kEnvironment>
void PathTracer::tracePacket(const Ray* cameraRays, Sampler* samplers, int n, Color* L, Counters& counters) const {
  PathState state[kPacket];
  // The packet's live paths, compacted into slots [0, live) after every depth: slot s holds path
  // lane[s], its current ray and that ray's closest hit.
  int lane[kPacket];
  Ray rays[kPacket];
  std::optional<Hit> hits[kPacket];
  Ray shadowRays[kPacket];
  int shadowLane[kPacket];
  bool occluded[kPacket];
  int live = std::min(n, kPacket);
  for (int s = 0; s < live; ++s) {
    lane[s] = s;
    rays[s] = cameraRays[s];
  }
  // Camera rays are coherent (one pixel's samples, or neighbouring pixels): Embree's coherent packet
  // traversal.
  ctx_.geometry.intersectPacket(rays, live, hits);
  Vec2 drawn[2][kPacket];
  for (int depth = 0; live > 0; ++depth) {
    // The step's two Sobol pairs, light point (dimension + 1) and BSDF direction (dimension + 4), for
    // the whole packet at once: the same numbers as one path at a time, a fraction of the instructions.
    if (sobol_) Sampler::sobolPairs(samplers, lane, live, 1, 4, drawn[0], drawn[1]);
    int shadows = 0, next = 0;
    for (int s = 0; s < live; ++s) {
      const int i = lane[s];
      Ray ray = rays[s];
      const Vec2 pre[2] = {drawn[0][s], drawn[1][s]};
      const StepResult r = step<kNee, kShadows, kEnvironment>(state[i], ray, hits[s], depth, samplers[i],
                                                               sobol_ ? pre : nullptr, shadowRays[shadows], counters);
      if (r.shadow) shadowLane[shadows++] = i;
      if (r.next) {
        // Slot next <= s: slot s has been read already, and so has every slot before it.
        lane[next] = i;
        rays[next++] = ray;
      }
    }
    if (shadows > 0) {
      ctx_.geometry.occludedPacket(shadowRays, shadows, occluded);
      for (int k = 0; k < shadows; ++k)
        if (!occluded[k]) state[shadowLane[k]].L += state[shadowLane[k]].nee;
    }
    live = next;
    if (live > 0) ctx_.geometry.intersectPacket(rays, live, hits, false);
  }
  for (int i = 0; i < std::min(n, kPacket); ++i) L[i] = state[i].L;
}

template <bool kNee, bool kShadows, bool kEnvironment>
PathTracer::StepResult PathTracer::step(PathState& st, Ray& ray, const std::optional<Hit>& hit, int depth,
                                        Sampler& sampler, const Vec2* drawn, Ray& shadowRay,
                                        Counters& counters) const {
  StepResult result;
  Color& L = st.L;
  Color& beta = st.beta;
  constexpr bool nee = kNee;
  // Not a template parameter: sixteen instantiations of this kernel in one unit made the compiler stop
  // inlining the sampler and the ray offsets into it (measured: +1.5 % instructions on the Cornell box);
  // one job-constant branch per use costs ~0.3 %.
  const bool extras = extras_.any();

  if (!hit) {
    // Only a ray that started inside a closed shape and still missed everything escaped through a
    // crack; rays leaving an open scene for the environment are the normal case.
    if (st.intoClosed) counters.add(Counters::escaped_rays);
    if constexpr (kEnvironment) {
      const Color Le = ctx_.lights.environment(ray.d);
      if (depth == 0 || st.specularBounce || strategy_ == LightStrategy::Bsdf || !nee) {
        L += beta * Le;
      } else if (strategy_ == LightStrategy::Mis) {
        L += beta * Le * powerHeuristic(st.prevPdf, ctx_.lights.pdfEnvironment(st.prevP, st.prevN, ray.d));
      }
    }
    return result;
  }

  // Emission leaves the front side only, unless the material is two-sided (CONTRACT §2). After a
  // non-specular bounce, NEE also found this emitter: weight by MIS (or leave it to NEE entirely for
  // the light-only strategy).
  const Color Le = extras ? extras_.emitted(ctx_, *hit, -ray.d, counters)
                           : ctx_.lights.emitted(hit->shape, hit->prim, hit->p, -ray.d);
  // Tests are written `!= 0` so that a NaN propagates to the sample, where it is dropped and counted.
  if (Le.x != 0.f || Le.y != 0.f || Le.z != 0.f) {
    if (depth == 0 || st.specularBounce || strategy_ == LightStrategy::Bsdf || !nee) {
      L += beta * Le;
    } else if (strategy_ == LightStrategy::Mis && areaLights_) {
      const float lightPdf = ctx_.lights.pdfArea(hit->shape, hit->prim, st.prevP, hit->p, hit->ng);
      L += beta * Le * powerHeuristic(st.prevPdf, lightPdf);
    }
  }
  // pbrt's depth convention: max_depth 1 = emission seen directly + direct lighting at the first hit.
  if (depth == maxDepth_) return result;

  // An untextured material's Bsdf is shaded in place (built once per job); others are resolved here.
  const Bsdf* constant = extras_.vertexColors ? nullptr : ctx_.materials.constantBsdf(hit->material);
  const std::optional<Bsdf> resolved =
      constant ? std::nullopt
               : std::optional<Bsdf>(extras ? extras_.bsdf(ctx_, *hit, counters)
                                            : ctx_.materials.bsdf(hit->material, hit->uv, UvDerivatives{}, counters));
  const Bsdf& bsdf = constant ? *constant : *resolved;
  const Vec3 wo = -ray.d;
  const auto [ng, ns, frame, opaque] = orientShadingFrame(bsdf, wo, hit->ng, extras ? extras_.normal(ctx_, *hit, counters) : hit->ns);
  const Vec3 woL = frame.toLocal(wo);

  // Next-event estimation. The light dimensions are drawn even when unused so that the BSDF
  // dimensions of every bounce stay aligned across pixels (better stratification).
  // With one light there is nothing to choose (a mesh light picks its triangle from ul2).
  float ul = 0.f;
  if (singleLight_) sampler.skip(1);
  else ul = sampler.get1D();
  // The pairs the packet drew for this step (Sobol), else drawn here.
  const auto pair = [&](int k) {
    if (!drawn) return sampler.get2D();
    sampler.skip(2);
    return drawn[k];
  };
  const Vec2 ul2 = pair(0);
  // Lights are sampled from a point a couple of ulps off the surface (pLight), so that a point exactly
  // on an emissive sphere is unambiguously inside or outside it, while the light's geometry (distance,
  // cosines) stays that of the hit point. The shadow ray starts at the robust origin pShade, offset by
  // the hit's error bound, which can be far larger (huge triangles, coordinates far from the origin)
  // and would bias the light geometry if the light were sampled from there.
  const Vec3 pLight = offsetRayOrigin(hit->p, ng, gammaBound(2) * absComponents(hit->p));
  const Vec3 pShade = offsetRayOrigin(hit->p, ng, hit->pError);
  if (kNee && bsdf.hasNonSpecular()) {
    if (std::optional<LightSample> ls = ctx_.lights.sample(pLight, ns, ul, ul2)) {
      if (extras) ls->Li *= extras_.lightTexel(ctx_, *ls, counters);
      const bool use = ls->delta || strategy_ != LightStrategy::Bsdf;
      if (use && ls->pdf > 0.f && (ls->Li.x != 0.f || ls->Li.y != 0.f || ls->Li.z != 0.f) &&
          (!opaque || glm::dot(ls->wi, ng) > 0.f)) {
        const Vec3 wiL = frame.toLocal(ls->wi);
        // f and the BSDF's pdf of wi in one evaluation (the MIS weight below needs both).
        float bsdfPdf = 0.f;
        const Color f = bsdf.evalPdf(woL, wiL, bsdfPdf) * std::fabs(wiL.z);
        if (f.x != 0.f || f.y != 0.f || f.z != 0.f) {
          counters.add(Counters::light_samples);
          const float w = (ls->delta || strategy_ == LightStrategy::Light) ? 1.f : powerHeuristic(ls->pdf, bsdfPdf);
          // Added to L now, or by the packet once its shadow ray is found unoccluded: either way before
          // this path's next emission, so L sums the same terms in the same order as a path alone.
          const Color contribution = beta * f * ls->Li * (w / ls->pdf);
          if (kShadows && ls->castsShadows) {
            counters.add(Counters::shadow_rays);
            // A transmissive surface passes light from behind it: the shadow ray then starts on that side.
            const Vec3 origin =
                opaque || glm::dot(ls->wi, ng) > 0.f ? pShade : offsetRayOrigin(hit->p, -ng, hit->pError);
            shadowRay = shadowRayTo(origin, pLight, ls->wi, ls->dist);
            st.nee = contribution;
            result.shadow = true;
          } else {
            L += contribution;
          }
        }
      }
    }
  }

  // One BSDF sample continues the path.
  float uc = 0.f;
  if (bsdf.usesLobeChoice()) uc = sampler.get1D();
  else sampler.skip(1);
  const Vec2 u = pair(1);
  BsdfSample sampled;
  if (!bsdf.sample(woL, uc, u, sampled) || !(sampled.pdf > 0.f)) return result;
  const BsdfSample* const bs = &sampled;
  const Vec3 wi = frame.toWorld(bs->wi);
  // A reflection that the shading normal allows but the true surface does not would leak light.
  if (opaque && glm::dot(wi, ng) <= 0.f) return result;
  beta *= bs->f * (std::fabs(bs->wi.z) / bs->pdf);
  if (bs->flags & kBsdfTransmission) {
    counters.add(Counters::refraction_events);
    st.etaScale *= sqr(bs->eta);
  } else if (bs->isSpecular()) {
    counters.add(Counters::specular_events);
    if (bs->flags & kBsdfCoat) counters.add(Counters::clearcoat_events);
  } else if (bs->flags & kBsdfGlossy) {
    counters.add(Counters::glossy_events);
    if (bs->flags & kBsdfCoat) counters.add(Counters::clearcoat_events);
  }
  st.specularBounce = bs->isSpecular();
  st.prevPdf = bs->pdf;
  st.prevP = pLight;
  st.prevN = ns;
  if (beta.x == 0.f && beta.y == 0.f && beta.z == 0.f) return result;

  // Russian roulette: never in the first rr_depth bounces; afterwards survive with probability
  // min(1, sqrt(max(beta))) and divide by it, so the estimator stays unbiased. The square root (as in
  // Cycles) ends paths later than max(beta) itself: on the classic Cornell box the paths that max(beta)
  // cut were worth their cost, 0.81x the variance for 1.06x the work per sample (docs/rendering.md).
  if (depth + 1 > rrDepth_) {
    const float survive = std::sqrt(maxComponent(beta * st.etaScale));
    if (survive < 1.f) {
      if (sampler.getUnstratified1D() >= survive) {
        counters.add(Counters::russian_roulette_kills);
        return result;
      }
      beta /= survive;
    }
  }
  // An opaque reflection leaves on ng's side (checked above), so spawnRay's origin would be pShade
  // itself, bit for bit: reuse it. Transmission spawns on whichever side wi points to.
  ray = opaque ? Ray{pShade, wi} : spawnRay(*hit, wi);
  st.intoClosed = glm::dot(hit->closedOutward, wi) < 0.f;
  counters.add(Counters::bounce_rays);
  result.next = true;
  return result;
}

}  // namespace lucent
