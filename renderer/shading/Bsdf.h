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
#include "renderer/shading/GgxTables.h"

namespace lucent {

enum BsdfFlags : std::uint8_t {
  kBsdfReflection = 1,
  kBsdfTransmission = 2,
  kBsdfDiffuse = 4,
  kBsdfGlossy = 8,
  kBsdfSpecular = 16,
  kBsdfCoat = 32,  // a sample of the clear coat's lobe (counted as clearcoat_events)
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

// The parameters of the microfacet material (glTF 2.0 metallic-roughness with the KHR_materials_ior,
// _specular, _transmission and _clearcoat extensions), resolved at a hit.
struct MicrofacetParams {
  Color base{0.8f};          // base colour: diffuse albedo, metal F0, transmission tint
  float roughness = 0.5f;    // perceptual: alpha = roughness^2 (>= 1e-3); 0 is a smooth interface
  float metallic = 0.f;
  float ior = 1.5f;          // the dielectric's F0 = ((ior - 1) / (ior + 1))^2, and its refraction
  float specular = 1.f;      // KHR_materials_specular: scales the dielectric's F0 and F90
  Color specularColor{1.f};  // KHR_materials_specular: tints the dielectric's F0
  float transmission = 0.f;  // the dielectric's share that is a rough glass instead of a diffuse base
  float clearcoat = 0.f;     // a second GGX layer on top (ior 1.5)
  float clearcoatRoughness = 0.f;
};

float fresnelDielectric(float cosThetaI, float eta);

class Bsdf {
public:
  // Parameters already resolved at the hit (textures evaluated).
  static Bsdf diffuse(Color albedo);
  static Bsdf blinnPhong(Color kd, Color ks, float exponent);
  static Bsdf mirror(Color albedo);
  static Bsdf dielectric(float ior);
  // The energy-conserving microfacet material (Microfacet.cpp says how): GGX with multiple-scattering
  // compensation, a diffuse base under it by albedo scaling, optional rough transmission and clear coat.
  static Bsdf microfacet(const MicrofacetParams& p);
  static Bsdf microfacet(Color albedo, float roughness, float metallic) {
    MicrofacetParams p;
    p.base = albedo, p.roughness = roughness, p.metallic = metallic;
    return microfacet(p);
  }

  Color eval(const Vec3& wo, const Vec3& wi) const;  // f(wo, wi); zero for specular lobes
  float pdf(const Vec3& wo, const Vec3& wi) const;   // zero for specular lobes
  // Both at once (shares the half vector and Fresnel terms): NEE with MIS needs f and the BSDF pdf.
  // Inline for a Lambertian-only BSDF (the common case: NEE and sample() then make no call).
  Color evalPdf(const Vec3& wo, const Vec3& wi, float& pdf) const {
    pdf = 0.f;
    if (lobe_ != Lobe::None) return lobesEvalPdf(wo, wi, pdf);
    if (!(wo.z > 0.f) || !(wi.z > 0.f)) return Color(0.f);
    if (flags_ & kBsdfDiffuse) pdf = cosineHemispherePdf(wi.z);
    return (flags_ & kBsdfDiffuse) ? kd_ * kInvPi : Color(0.f);
  }
  // uc picks a lobe, u samples it. nullopt when the sample carries no energy.
  std::optional<BsdfSample> sample(const Vec3& wo, float uc, const Vec2& u) const {
    BsdfSample s;
    if (!sample(wo, uc, u, s)) return std::nullopt;
    return s;
  }
  // The same into `s` (false: no sample; `s` is then unspecified). What the path tracer calls: an
  // optional returned through two inline calls had its fields stored one by one and reloaded as
  // vectors, a store-forwarding stall on every bounce (perf, issue 29 §3).
  bool sample(const Vec3& wo, float uc, const Vec2& u, BsdfSample& s) const {
    if (lobe_ != Lobe::None) {
      const std::optional<BsdfSample> o = sampleLobes(wo, uc, u);
      if (!o) return false;
      s = *o;
      return true;
    }
    // Lambertian only (the common case), inline: sampleLobes' diffuse branch, which it always takes
    // (its lobe probability is 0).
    if (flags_ == 0 || !(wo.z > kBsdfMinCos)) return false;
    s.wi = sampleCosineHemisphere(u);
    s.flags = kBsdfReflection | kBsdfDiffuse;
    s.eta = 1.f;
    return value(wo, s);
  }

  // The delta (specular) lobes at wo, deterministically, for Whitted's recursion: each with its
  // direction and throughput weight f |cos| / pdf (reflection first). Returns how many (0 to 2).
  int specularBranches(const Vec3& wo, BsdfSample out[2]) const;

  // Directional albedo at wo: the fraction of a uniform environment's radiance that the BSDF sends
  // towards wo (reflection plus transmission, radiance scaling excluded), from the microfacet tables;
  // exact for diffuse, mirror and dielectric, Real-Time Rendering's kd + ks for phong.
  // withSpecular false leaves out the delta lobes (Whitted traces those).
  Color albedo(const Vec3& wo, bool withSpecular = true) const;
  // The rasterizer's split of eval: f = diffuseColor() * d + the returned rest, d the diffuse factor
  // (1/pi for a Lambertian, the albedo-scaling weight / pi for microfacet), so a textured or per-pixel
  // diffuse colour multiplies d alone. minAlpha widens the GGX lobes (the rasterizer's representative
  // points of an area light; energy is kept, GGX's D being normalized). Both directions above.
  Color evalSplit(const Vec3& wo, const Vec3& wi, float& d, float minAlpha = 0.f) const;
  // The albedo's diffuse part over diffuseColor() (so albedo(wo) = diffuseColor() * this + the rest).
  float diffuseAlbedoFactor(const Vec3& wo) const;

  std::uint8_t flags() const { return flags_; }
  // Whether sample() reads its uc argument (a lobe or reflect/refract choice); a Lambertian-only BSDF
  // does not, so the caller may skip drawing it.
  bool usesLobeChoice() const { return lobe_ != Lobe::None; }
  bool hasNonSpecular() const { return flags_ & (kBsdfDiffuse | kBsdfGlossy); }
  bool isPureSpecular() const { return (flags_ & kBsdfSpecular) && !hasNonSpecular(); }
  bool isTransmissive() const { return flags_ & kBsdfTransmission; }
  bool hasClearcoat() const { return lobe_ == Lobe::Layered && layer_.coat > 0.f; }
  MaterialType type() const { return type_; }
  // Parameters for Blinn-Phong approximations (raster, Whitted). For microfacet: diffuseColor() is
  // the diffuse base albedo * (1 - metallic) (1 - transmission), specularColor() the reflection's F0,
  // exponent() the Blinn-Phong exponent 2/alpha^2 - 2 that matches GGX's highlight width. For mirror:
  // specularColor() is the albedo.
  Color diffuseColor() const { return kd_; }
  Color specularColor() const { return ks_; }
  float exponent() const { return exponent_; }
  float ior() const { return ior_; }
  float alpha() const { return alpha_; }
  float metallic() const { return metallic_; }

private:
  // Phong, mirror and dielectric are at most two lobes: a Lambertian base (kd_) and one specular-ish
  // lobe. Microfacet is Layered: its lobes (the diffuse base, the GGX reflection and its
  // multiple-scattering compensation, the clear coat, the rough glass) live in layer_ and Microfacet.cpp.
  enum class Lobe : std::uint8_t { None, Phong, SpecularReflection, SpecularDielectric, Layered };

  // The microfacet material's precomputed constants (Microfacet.cpp).
  struct Layer {
    // Base reflection: F = f0 + fMetal (1 - c)^5 + fDiel w(c), the metal's Schlick term and the opaque
    // dielectric's exact Fresnel shape w (shapeF0: Fr at normal incidence, shapeNorm = 1 / (1 -
    // shapeF0)) together, and their multiple-scattering colour (Kulla-Conty's Fresnel-average term);
    // msNorm = 1 / (pi (1 - Eavg)).
    Color f0{0.f};
    Color fMetal{0.f}, fDiel{0.f};
    float shapeF0 = 0.f, shapeNorm = 1.f;
    Color fms{0.f};
    float msNorm = 0.f;
    // The dielectric's reflection energy (scalar, its F0's largest channel) that weights the diffuse
    // base: 1 - Es(mu), normalized by diffNorm = 1 / (pi (1 - Es_avg)).
    float dF0 = 0.f, dF90 = 0.f, dFms = 0.f, diffNorm = 0.f;
    float rough = 0.f;  // perceptual roughness (table lookups)
    ggx::Row row;
    ggx::DielectricRow drow;  // the dielectric's albedo with its Fresnel shape
    // Rough glass: its share, the transmission tint (base colour); ior_ and alpha_ are shared.
    float glass = 0.f;
    Color tint{1.f};
    Color gF0{0.04f};  // the glass's Fresnel F0 (KHR_materials_specular's) and largest channel, F90
    float gF0m = 0.04f, gF90 = 1.f;
    // Clear coat: strength, alpha (0 = smooth), table row, multiple-scattering terms, and the
    // normalizations of its attenuation of the cosine lobe's two terms.
    float coat = 0.f, coatAlpha = 0.f, coatRough = 0.f, coatFms = 0.f, coatMsNorm = 0.f;
    float coatDiffK = 1.f, coatMsK = 1.f;
    ggx::Row coatRow;
    ggx::DielectricRow coatDrow;  // its albedo with the exact Fresnel shape at ior 1.5
  };
  struct Terms;  // the table values at one direction (Microfacet.cpp)

  float specularProbability(const Vec3& wo) const;  // probability of sampling the second lobe
  Color diffuseEval(const Vec3& wo, const Vec3& wi) const;
  // evalPdf for every BSDF but the Lambertian-only one.
  Color lobesEvalPdf(const Vec3& wo, const Vec3& wi, float& pdf) const;
  // The second lobe's f and (unweighted) pdf for wo, wi both above the surface.
  Color lobeEvalPdf(const Vec3& wo, const Vec3& wi, float& pdf) const;
  std::optional<BsdfSample> sampleLobes(const Vec3& wo, float uc, const Vec2& u) const;
  // A sampled direction's f and pdf, or nothing when it carries no energy (both paths of sample()).
  std::optional<BsdfSample> withValue(const Vec3& wo, BsdfSample s) const {
    if (!value(wo, s)) return std::nullopt;
    return s;
  }
  // The same in place: false when it carries no energy.
  bool value(const Vec3& wo, BsdfSample& s) const {
    if (!(s.wi.z > 0.f)) return false;
    s.f = evalPdf(wo, s.wi, s.pdf);
    return s.pdf > 0.f && maxComponent(s.f) > 0.f;
  }
  std::optional<BsdfSample> lobeSample(const Vec3& wo, float uc, const Vec2& u, float prob) const;

  // Microfacet.cpp.
  Terms terms(float mu) const;
  // The dielectric's Fresnel shape w(c) and the base reflection's F at c = wo.h.
  float dielectricShape(float c) const {
    return std::clamp((fresnelDielectric(c, ior_) - layer_.shapeF0) * layer_.shapeNorm, 0.f, 1.f);
  }
  Color baseFresnel(float c) const;
  // The glass's Fresnel term at c = wo.h (from outside F0 + (F90 - F0) w with KHR_materials_specular's
  // F0, F90; from inside the exact term at 1 / ior), fm its largest channel (the reflection's
  // probability; the transmission is weighted by 1 - fm); and its albedo normalization at mu.
  Color glassFresnel(float c, bool inside, float& fm) const;
  float glassNorm(float mu, bool inside) const;
  static constexpr int kLobes = 5;  // cosine, GGX, coat, glass, compensation (Microfacet.cpp)
  void lobeWeights(const Terms& o, float w[kLobes]) const;
  Color layeredEvalPdf(Vec3 wo, Vec3 wi, float& pdf, float minAlpha = 0.f, float* diffuse = nullptr) const;
  std::optional<BsdfSample> layeredSample(Vec3 wo, float uc, const Vec2& u) const;
  int layeredBranches(Vec3 wo, BsdfSample out[2]) const;
  Color layeredAlbedo(const Vec3& wo, bool withSpecular, float* diffuse) const;

  MaterialType type_ = MaterialType::Diffuse;
  std::uint8_t flags_ = 0;
  Lobe lobe_ = Lobe::None;
  Color kd_{0.f};      // diffuse albedo / phong kd / microfacet diffuse base albedo (1-metallic)(1-transmission)
  Color ks_{0.f};      // phong ks / microfacet F0 / mirror albedo
  float exponent_ = 0.f;
  float ior_ = 1.5f;
  float alpha_ = 0.f;  // GGX alpha = max(roughness^2, 1e-3); 0 = smooth
  float metallic_ = 0.f;
  float specWeight_ = 0.f;  // phong: probability of sampling the specular lobe
  Layer layer_;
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
