#pragma once
// BSDFs in the local shading frame (normal = +z). A Bsdf is a small value (tagged lobe set), built per
// hit from a material and its textures; no heap allocation per hit. Two-sided: callers flip the frame so
// that wo.z >= 0 for opaque materials; dielectrics see the true side (wo.z < 0 = inside).
//
// Conventions shared by every lobe:
// - eval() and pdf() are zero for specular (delta) lobes, and zero for opaque lobes unless both wo and wi
//   are strictly above the surface (wo.z > 0, wi.z > 0).
// - sample() returns f, pdf with f * |wi.z| / pdf equal to the throughput weight (see weight()). For delta
//   lobes f is "albedo / |cos|" and pdf the discrete lobe probability, so the same formula holds.
// - For non-specular samples, sample().f == eval(wo, wi) and sample().pdf == pdf(wo, wi).
// - Dielectric transmission scales radiance by 1/eta^2 (radiance transport, pbrt-v4 §9.5).
#include <cstdint>
#include <optional>

#include "renderer/core/Math.h"
#include "renderer/scene/SceneDesc.h"

namespace lucent {

enum BsdfFlags : std::uint8_t {
  kBsdfReflection = 1,
  kBsdfTransmission = 2,
  kBsdfDiffuse = 4,
  kBsdfGlossy = 8,
  kBsdfSpecular = 16,
};

struct BsdfSample {
  Color f{0.f};      // BSDF value (for specular lobes: the delta's weight, so f*|cos|/pdf is the throughput)
  Vec3 wi{0.f};      // sampled incident direction, local frame
  float pdf = 0.f;   // solid-angle density (for specular: the discrete probability of the lobe)
  std::uint8_t flags = 0;
  float eta = 1.f;   // relative ior crossed (transmission), for radiance scaling / RR
  bool isSpecular() const { return flags & kBsdfSpecular; }
  bool isTransmission() const { return flags & kBsdfTransmission; }
  // Path throughput multiplier f * |cos(wi)| / pdf (pdf > 0 is guaranteed for returned samples).
  Color weight() const { return f * (std::abs(wi.z) / pdf); }
};

// Shirley-Chiu concentric mapping of [0,1)^2 onto the unit disk; cosine-weighted hemisphere sampling
// (Malley's method on it) and its density. Inline: every diffuse bounce samples one.
inline Vec2 sampleConcentricDisk(const Vec2& u) {
  const Vec2 o = 2.f * u - Vec2(1.f);
  if (o.x == 0.f && o.y == 0.f) return Vec2(0.f);
  float r, theta;
  if (std::abs(o.x) > std::abs(o.y)) {
    r = o.x;
    theta = 0.25f * kPi * (o.y / o.x);
  } else {
    r = o.y;
    theta = 0.5f * kPi - 0.25f * kPi * (o.x / o.y);
  }
  return r * Vec2(std::cos(theta), std::sin(theta));
}
inline Vec3 sampleCosineHemisphere(const Vec2& u) {
  const Vec2 d = sampleConcentricDisk(u);
  return {d.x, d.y, safeSqrt(1.f - d.x * d.x - d.y * d.y)};
}
inline float cosineHemispherePdf(float cosTheta) { return cosTheta > 0.f ? cosTheta * kInvPi : 0.f; }
// Below this |cos theta_o| a direction is tangent to the surface and carries nothing.
inline constexpr float kBsdfMinCos = 1e-20f;

class Bsdf {
public:
  // Parameters already resolved at the hit (textures evaluated).
  static Bsdf diffuse(Color albedo);
  static Bsdf blinnPhong(Color kd, Color ks, float exponent);
  static Bsdf mirror(Color albedo);
  static Bsdf dielectric(float ior);
  // roughness is perceptual (alpha = roughness^2, clamped to >= 1e-3); roughness 0 is a smooth
  // (specular) interface: a delta reflection with Schlick Fresnel over the diffuse base.
  static Bsdf microfacet(Color albedo, float roughness, float metallic);

  Color eval(const Vec3& wo, const Vec3& wi) const;  // f(wo, wi); zero for specular lobes
  float pdf(const Vec3& wo, const Vec3& wi) const;   // zero for specular lobes
  // Both at once (shares the half vector and Fresnel terms): NEE with MIS needs f and the BSDF pdf.
  // Inline for a Lambertian-only BSDF (the common case: NEE and sample() then make no call).
  Color evalPdf(const Vec3& wo, const Vec3& wi, float& pdf) const {
    pdf = 0.f;
    if (!(wo.z > 0.f) || !(wi.z > 0.f) || lobe_ == Lobe::SpecularDielectric) return Color(0.f);
    if (lobe_ == Lobe::None && !coupled_) {
      // The mixture of mixtureEvalPdf with its zero second lobe, bit for bit (adding the lobe's 0 and
      // weighting by 1 - 0 change nothing), without its two calls.
      if (flags_ & kBsdfDiffuse) pdf = cosineHemispherePdf(wi.z);
      return (flags_ & kBsdfDiffuse) ? kd_ * kInvPi : Color(0.f);
    }
    return mixtureEvalPdf(wo, wi, pdf);
  }
  // uc picks a lobe, u samples it. nullopt when the sample carries no energy.
  std::optional<BsdfSample> sample(const Vec3& wo, float uc, const Vec2& u) const {
    if (lobe_ != Lobe::None) return sampleLobes(wo, uc, u);
    // Lambertian only (the common case), inline: sampleLobes' diffuse branch, which it always takes
    // (its lobe probability is 0).
    if (flags_ == 0 || !(wo.z > kBsdfMinCos)) return std::nullopt;
    BsdfSample s;
    s.wi = sampleCosineHemisphere(u);
    s.flags = kBsdfReflection | kBsdfDiffuse;
    return withValue(wo, s);
  }

  std::uint8_t flags() const { return flags_; }
  // Whether sample() reads its uc argument (a lobe or reflect/refract choice); a Lambertian-only BSDF
  // does not, so the caller may skip drawing it.
  bool usesLobeChoice() const { return lobe_ != Lobe::None; }
  bool hasNonSpecular() const { return flags_ & (kBsdfDiffuse | kBsdfGlossy); }
  bool isPureSpecular() const { return (flags_ & kBsdfSpecular) && !hasNonSpecular(); }
  bool isTransmissive() const { return flags_ & kBsdfTransmission; }
  MaterialType type() const { return type_; }
  // Parameters for Blinn-Phong approximations (raster, Whitted). For microfacet: diffuseColor() is
  // albedo * (1 - metallic), specularColor() is F0, exponent() the Blinn-Phong exponent 2/alpha^2 - 2
  // that matches GGX's highlight width. For mirror: specularColor() is the albedo.
  Color diffuseColor() const { return kd_; }
  Color specularColor() const { return ks_; }
  float exponent() const { return exponent_; }
  float ior() const { return ior_; }
  float alpha() const { return alpha_; }
  float metallic() const { return metallic_; }

private:
  // A Bsdf is at most two lobes: a Lambertian base (kd_, optionally Fresnel-coupled for microfacet so
  // that base + coating conserve energy) and one specular-ish lobe of the kinds below. eval/pdf/sample
  // share the mixture logic; only the second lobe is dispatched on its kind.
  enum class Lobe : std::uint8_t { None, Phong, Ggx, SpecularReflection, SpecularDielectric };

  float specularProbability(const Vec3& wo) const;  // probability of sampling the second lobe
  Color diffuseEval(const Vec3& wo, const Vec3& wi) const;
  // evalPdf for wo, wi above the surface and a BSDF with a second lobe or a coupled base.
  Color mixtureEvalPdf(const Vec3& wo, const Vec3& wi, float& pdf) const;
  // The second lobe's f and (unweighted) pdf for wo, wi both above the surface.
  Color lobeEvalPdf(const Vec3& wo, const Vec3& wi, float& pdf) const;
  std::optional<BsdfSample> sampleLobes(const Vec3& wo, float uc, const Vec2& u) const;
  // A sampled direction's f and pdf, or nothing when it carries no energy (both paths of sample()).
  std::optional<BsdfSample> withValue(const Vec3& wo, BsdfSample s) const {
    if (!(s.wi.z > 0.f)) return std::nullopt;
    s.f = evalPdf(wo, s.wi, s.pdf);
    if (!(s.pdf > 0.f) || !(maxComponent(s.f) > 0.f)) return std::nullopt;
    return s;
  }
  std::optional<BsdfSample> lobeSample(const Vec3& wo, float uc, const Vec2& u, float prob) const;

  MaterialType type_ = MaterialType::Diffuse;
  std::uint8_t flags_ = 0;
  Lobe lobe_ = Lobe::None;
  bool coupled_ = false;  // microfacet: base weighted by (1 - F(cos_o)) (1 - F(cos_i))
  Color kd_{0.f};      // diffuse albedo / phong kd / microfacet diffuse base albedo*(1-metallic)
  Color ks_{0.f};      // phong ks / microfacet F0 / mirror albedo
  float exponent_ = 0.f;
  float ior_ = 1.5f;
  float alpha_ = 0.f;  // GGX alpha = max(roughness^2, 1e-3)
  float metallic_ = 0.f;
  float specWeight_ = 0.f;  // phong: probability of sampling the specular lobe
};

// Exact unpolarized Fresnel reflectance of a dielectric interface. cosThetaI is signed: > 0 when the
// incident direction is on the side of the normal (outside), eta = ior_inside / ior_outside. Returns 1
// under total internal reflection.
float fresnelDielectric(float cosThetaI, float eta);

// Schlick's approximation F0 + (1 - F0)(1 - cos)^5.
Color fresnelSchlick(const Color& f0, float cosTheta);

// Refraction of w (pointing away from the surface, local frame, either side) through the interface with
// eta = ior_inside / ior_outside. Returns nullopt under total internal reflection. etaRel receives the
// relative ior crossed (eta when entering, 1/eta when leaving).
std::optional<Vec3> refract(const Vec3& w, float eta, float* etaRel = nullptr);

Vec3 sampleUniformSphere(const Vec2& u);

}  // namespace lucent
