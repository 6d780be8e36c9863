#include "renderer/trace/FeatureTracer.h"

#include "renderer/core/Rng.h"

namespace lucent {

namespace {
// Mirrors facing mirrors: the guides need the surface behind a few specular bounces, not all of them.
constexpr int kMaxSpecularChain = 8;

// What a surface reflects in all, the colour a denoiser demodulates by: the diffuse albedo plus the
// specular colour (microfacet F0, phong ks, a mirror's albedo); glass passes everything.
Color reflectance(const Bsdf& b) {
  switch (b.type()) {
    case MaterialType::Diffuse: return b.diffuseColor();
    case MaterialType::Phong:
    case MaterialType::Microfacet: return glm::min(b.diffuseColor() + b.specularColor(), Color(1.f));
    case MaterialType::Mirror: return b.specularColor();
    case MaterialType::Dielectric: return Color(1.f);
  }
  return Color(1.f);
}
}  // namespace

FeatureTracer::FeatureTracer(const TraceContext& ctx)
    : ctx_(ctx), extras_(ctx), maxChain_(std::min(kMaxSpecularChain, std::max(ctx.scene.render.max_depth, 0))) {}

FeatureSample FeatureTracer::sample(const Ray& cameraRay, const std::optional<Hit>& first, std::uint64_t key,
                                    Counters& counters) const {
  FeatureSample f;
  Color tint(1.f);
  float depth = 0.f;
  Ray ray = cameraRay;
  std::optional<Hit> hit = first;
  for (int bounce = 0;; ++bounce) {
    if (!hit) {
      // Escaped (the environment or black): nothing to guide by but the tint of the mirrors on the way.
      f.albedo = tint;
      return f;
    }
    depth += hit->t * glm::length(ray.d);
    const Bsdf* constant = extras_.vertexColors ? nullptr : ctx_.materials.constantBsdf(hit->material);
    const std::optional<Bsdf> resolved =
        constant ? std::nullopt : std::optional<Bsdf>(extras_.bsdf(ctx_, *hit, counters));
    const Bsdf& bsdf = constant ? *constant : *resolved;
    const Vec3 wo = -glm::normalize(ray.d);
    const auto [ng, ns, frame, opaque] = orientShadingFrame(bsdf, wo, hit->ng, extras_.normal(ctx_, *hit, counters));
    const bool emitter = ctx_.lights.isEmissive(hit->shape);
    if (emitter || !bsdf.isPureSpecular() || bounce >= maxChain_) {
      // An emitter shows its own light: demodulating it by its (often black) albedo would divide by
      // zero, so it counts as white.
      f.albedo = emitter ? tint : tint * reflectance(bsdf);
      f.normal = ns;
      f.depth = depth;
      return f;
    }
    // A mirror or smooth glass: its one sampled direction (reflect or refract by Fresnel for glass),
    // with the BSDF's own weight as the tint.
    Pcg32 rng(hashCombine(key, std::uint64_t(bounce)));
    const float uc = rng.uniform();
    const std::optional<BsdfSample> bs = bsdf.sample(frame.toLocal(wo), uc, Vec2(rng.uniform(), rng.uniform()));
    if (!bs || !(bs->pdf > 0.f)) {
      f.albedo = Color(0.f);
      f.normal = ns;
      f.depth = depth;
      return f;
    }
    tint *= bs->weight();
    const Vec3 wi = frame.toWorld(bs->wi);
    ray = spawnRay(*hit, wi);
    counters.add(Counters::feature_rays);
    hit = ctx_.geometry.intersect(ray);
  }
}

}  // namespace lucent
