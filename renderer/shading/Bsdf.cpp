#include "renderer/shading/Bsdf.h"

#include <cmath>

namespace lucent {

namespace {

// Below this |cos| a direction is treated as lying in the surface: delta lobes divide by |cos|, and a
// ray exactly tangent carries no energy. 1e-20 is far below anything a float direction produces except
// on purpose, and keeps albedo / |cos| finite (<= 1e20).
constexpr float kMinCos = kBsdfMinCos;
constexpr float kMinAlpha = 1e-3f;

inline Vec3 reflectZ(const Vec3& w) { return {-w.x, -w.y, w.z}; }
inline Vec3 reflectAbout(const Vec3& w, const Vec3& h) { return 2.f * glm::dot(w, h) * h - w; }

inline float schlickWeight(float cosTheta) {
  const float m = std::clamp(1.f - cosTheta, 0.f, 1.f);
  const float m2 = m * m;
  return m2 * m2 * m;
}

// GGX (Trowbridge-Reitz) normal distribution, isotropic, written so that it is finite for any h.z:
// D = alpha^2 / (pi ((alpha^2 - 1) cos^2 + 1)^2), whose denominator is >= pi alpha^4 > 0.
inline float ggxD(float cosH, float alpha) {
  const float a2 = alpha * alpha;
  const float d = (a2 - 1.f) * cosH * cosH + 1.f;
  return a2 / (kPi * d * d);
}

// sqrt(cos^2 + alpha^2 sin^2): with it, G1 = 2 cos / (cos + S) and Smith's separable
// D G1 G1 / (4 cos_o cos_i) = D / ((cos_i + S_i) (cos_o + S_o)), both finite as the cosines go to zero.
inline float ggxS(float cosTheta, float alpha) {
  const float c2 = cosTheta * cosTheta;
  return std::sqrt(std::max(0.f, c2 + alpha * alpha * (1.f - c2)));
}

// Heitz 2018, "Sampling the GGX Distribution of Visible Normals" (isotropic alpha), wo.z > 0.
Vec3 sampleGgxVisibleNormal(const Vec3& wo, float alpha, const Vec2& u) {
  const Vec3 vh = glm::normalize(Vec3(alpha * wo.x, alpha * wo.y, wo.z));
  const float lensq = vh.x * vh.x + vh.y * vh.y;
  const Vec3 t1 = lensq > 0.f ? Vec3(-vh.y, vh.x, 0.f) / std::sqrt(lensq) : Vec3(1.f, 0.f, 0.f);
  const Vec3 t2 = glm::cross(vh, t1);
  const float r = std::sqrt(u.x);
  const float phi = 2.f * kPi * u.y;
  const float p1 = r * std::cos(phi);
  float p2 = r * std::sin(phi);
  const float s = 0.5f * (1.f + vh.z);
  p2 = (1.f - s) * safeSqrt(1.f - p1 * p1) + s * p2;
  const Vec3 nh = p1 * t1 + p2 * t2 + safeSqrt(1.f - p1 * p1 - p2 * p2) * vh;
  return glm::normalize(Vec3(alpha * nh.x, alpha * nh.y, std::max(1e-7f, nh.z)));
}

}  // namespace

// ---------------------------------------------------------------------------------------------------
// Free helpers

float fresnelDielectric(float cosThetaI, float eta) {
  if (eta == 1.f) return 0.f;  // index-matched: no interface at all, even at grazing incidence
  cosThetaI = std::clamp(cosThetaI, -1.f, 1.f);
  if (cosThetaI < 0.f) {
    eta = 1.f / eta;
    cosThetaI = -cosThetaI;
  }
  const float sin2I = 1.f - cosThetaI * cosThetaI;
  const float sin2T = sin2I / (eta * eta);
  if (sin2T >= 1.f) return 1.f;  // total internal reflection
  const float cosT = safeSqrt(1.f - sin2T);
  // Both denominators are > 0: cosT > 0 here, eta > 0.
  const float rParl = (eta * cosThetaI - cosT) / (eta * cosThetaI + cosT);
  const float rPerp = (cosThetaI - eta * cosT) / (cosThetaI + eta * cosT);
  return 0.5f * (rParl * rParl + rPerp * rPerp);
}

Color fresnelSchlick(const Color& f0, float cosTheta) { return f0 + (Color(1.f) - f0) * schlickWeight(cosTheta); }

std::optional<Vec3> refract(const Vec3& w, float eta, float* etaRel) {
  float cosI = w.z;
  float sign = 1.f;
  if (cosI < 0.f) {
    eta = 1.f / eta;
    cosI = -cosI;
    sign = -1.f;
  }
  const float sin2I = std::max(0.f, 1.f - cosI * cosI);
  const float sin2T = sin2I / (eta * eta);
  if (sin2T >= 1.f) return std::nullopt;
  const float cosT = safeSqrt(1.f - sin2T);
  const Vec3 wt = -w / eta + (cosI / eta - cosT) * Vec3(0.f, 0.f, sign);
  if (etaRel) *etaRel = eta;
  return glm::normalize(wt);
}


Vec3 sampleUniformSphere(const Vec2& u) {
  const float z = 1.f - 2.f * u.x;
  const float r = safeSqrt(1.f - z * z);
  const float phi = 2.f * kPi * u.y;
  return {r * std::cos(phi), r * std::sin(phi), z};
}

// ---------------------------------------------------------------------------------------------------
// Construction

Bsdf Bsdf::diffuse(Color albedo) {
  Bsdf b;
  b.type_ = MaterialType::Diffuse;
  b.kd_ = albedo;
  b.flags_ = maxComponent(albedo) > 0.f ? (kBsdfReflection | kBsdfDiffuse) : 0;
  return b;
}

Bsdf Bsdf::blinnPhong(Color kd, Color ks, float exponent) {
  Bsdf b;
  b.type_ = MaterialType::Phong;
  b.kd_ = kd;
  b.ks_ = ks;
  // Beyond 1e20 the lobe is a mirror to float precision; the cap keeps (p + 8) * pow(...) finite even for
  // an infinite exponent.
  b.exponent_ = exponent > 0.f ? std::min(exponent, 1e20f) : 0.f;
  const bool hasD = maxComponent(kd) > 0.f, hasS = maxComponent(ks) > 0.f;
  if (hasS) b.lobe_ = Lobe::Phong;
  if (hasD) b.flags_ |= kBsdfReflection | kBsdfDiffuse;
  if (hasS) b.flags_ |= kBsdfReflection | kBsdfGlossy;
  // Sample each lobe in proportion to its albedo, with the max component so a saturated colour is not
  // starved; keep either lobe at >= 5 % when both exist, so neither has a vanishing density.
  const float wd = hasD ? std::max(maxComponent(kd), 1e-6f) : 0.f;
  const float ws = hasS ? std::max(maxComponent(ks), 1e-6f) : 0.f;
  b.specWeight_ = (wd + ws) > 0.f ? ws / (wd + ws) : 0.f;
  if (hasD && hasS) b.specWeight_ = std::clamp(b.specWeight_, 0.05f, 0.95f);
  return b;
}

Bsdf Bsdf::mirror(Color albedo) {
  Bsdf b;
  b.type_ = MaterialType::Mirror;
  b.ks_ = albedo;
  b.lobe_ = Lobe::SpecularReflection;
  b.flags_ = maxComponent(albedo) > 0.f ? (kBsdfReflection | kBsdfSpecular) : 0;
  b.exponent_ = 1e6f;
  return b;
}

Bsdf Bsdf::dielectric(float ior) {
  Bsdf b;
  b.type_ = MaterialType::Dielectric;
  b.ior_ = ior > 0.f ? ior : 1.f;
  b.lobe_ = Lobe::SpecularDielectric;
  b.flags_ = kBsdfReflection | kBsdfTransmission | kBsdfSpecular;
  b.ks_ = Color(1.f);
  b.exponent_ = 1e6f;
  return b;
}

Bsdf Bsdf::microfacet(Color albedo, float roughness, float metallic) {
  Bsdf b;
  b.type_ = MaterialType::Microfacet;
  metallic = std::clamp(metallic, 0.f, 1.f);
  roughness = std::clamp(roughness, 0.f, 1.f);
  b.metallic_ = metallic;
  b.kd_ = albedo * (1.f - metallic);
  b.ks_ = glm::mix(Color(0.04f), albedo, metallic);
  b.coupled_ = true;
  const bool smooth = roughness == 0.f;
  b.alpha_ = smooth ? 0.f : std::max(roughness * roughness, kMinAlpha);
  b.lobe_ = smooth ? Lobe::SpecularReflection : Lobe::Ggx;
  b.exponent_ = smooth ? 1e6f : std::min(1e6f, 2.f / (b.alpha_ * b.alpha_) - 2.f);
  b.exponent_ = std::max(b.exponent_, 0.f);
  b.flags_ = kBsdfReflection | (smooth ? kBsdfSpecular : kBsdfGlossy);
  if (maxComponent(b.kd_) > 0.f) b.flags_ |= kBsdfDiffuse;
  return b;
}

// ---------------------------------------------------------------------------------------------------
// Mixture

float Bsdf::specularProbability(const Vec3& wo) const {
  switch (lobe_) {
    case Lobe::None: return 0.f;
    case Lobe::Phong: return specWeight_;
    case Lobe::SpecularDielectric: return 1.f;
    case Lobe::SpecularReflection:
    case Lobe::Ggx: {
      if (type_ == MaterialType::Mirror) return 1.f;
      // Microfacet: the coating reflects about F(cos_o); the base gets the rest.
      const float fs = maxComponent(fresnelSchlick(ks_, std::abs(wo.z)));
      const float fd = maxComponent(kd_) * (1.f - 0.04f - 0.96f * schlickWeight(std::abs(wo.z)));
      if (fd <= 0.f) return 1.f;
      return std::clamp(fs / (fs + fd), 0.05f, 0.95f);
    }
  }
  return 0.f;
}

Color Bsdf::diffuseEval(const Vec3& wo, const Vec3& wi) const {
  if (!(flags_ & kBsdfDiffuse)) return Color(0.f);
  Color f = kd_ * kInvPi;
  if (coupled_) {
    // glTF 2.0 appendix B's dielectric_brdf = fresnel_mix(ior 1.5, diffuse, specular) weights the base by
    // 1 - F(V.H). That gains energy at grazing incidence (the coating reflects F(cos_o) -> 1 while the
    // base keeps 1 - F(V.H) ~ 0.96 for most wi): a white dielectric of roughness 0.1 reflects 1.70 of
    // what it receives at cos_o = 0.02, 1.11 at roughness 0.5 (measured by bsdf_test's furnace). The base
    // is weighted instead by the energy the coating lets through on the way in and out,
    // (1 - F(cos_o)) (1 - F(cos_i)) with the same F0 = 0.04: the one deviation from appendix B, whose
    // metal and specular terms are used as written (gltf_brdf_test).
    f *= (1.f - (0.04f + 0.96f * schlickWeight(wo.z))) * (1.f - (0.04f + 0.96f * schlickWeight(wi.z)));
  }
  return f;
}

Color Bsdf::lobeEvalPdf(const Vec3& wo, const Vec3& wi, float& pdf) const {
  pdf = 0.f;
  switch (lobe_) {
    case Lobe::Phong: {
      const Vec3 h = glm::normalize(wo + wi);
      const float woh = glm::dot(wo, h);
      // pow of a value in [0, 1] underflows gracefully to 0 for any exponent, never overflows.
      const float cosP = std::pow(std::max(0.f, h.z), exponent_);
      // Half-vector density (p+1)/(2 pi) cos^p, mapped to wi by the 1 / (4 wo.h) Jacobian.
      if (woh > 0.f && h.z > 0.f) pdf = (exponent_ + 1.f) * kInv2Pi * cosP / (4.f * woh);
      return ks_ * ((exponent_ + 8.f) * (1.f / (8.f * kPi)) * cosP);
    }
    case Lobe::Ggx: {
      const Vec3 h = glm::normalize(wo + wi);
      const float woh = glm::dot(wo, h);
      const float D = ggxD(h.z, alpha_);
      const float sO = ggxS(wo.z, alpha_);
      // Visible-normal density G1(wo) max(0, wo.h) D(h) / cos_o, times 1 / (4 wo.h):
      // = D(h) / (2 (cos_o + S_o)).
      if (woh > 0.f) pdf = D / (2.f * (wo.z + sO));
      // glTF 2.0 appendix B.3.2: V = G / (4 |N.L| |N.V|) with Smith's separable G = G1(L) G1(V),
      // G1(X) = 2 |N.X| / (|N.X| + S_X), so V = 1 / ((|N.L| + S_L) (|N.V| + S_V)); finite at grazing.
      // The H.L, H.V > 0 conditions (chi+) hold for any reflection half vector of wo, wi above.
      const float denom = (wi.z + ggxS(wi.z, alpha_)) * (wo.z + sO);
      if (!(denom > 0.f) || !(woh > 0.f)) return Color(0.f);
      return fresnelSchlick(ks_, woh) * (D / denom);
    }
    default: return Color(0.f);  // delta lobes
  }
}

Color Bsdf::mixtureEvalPdf(const Vec3& wo, const Vec3& wi, float& pdf) const {
  float lobePdf = 0.f;
  const Color f = diffuseEval(wo, wi) + lobeEvalPdf(wo, wi, lobePdf);
  if (hasNonSpecular()) {
    const float ps = specularProbability(wo);
    const float pd = (flags_ & kBsdfDiffuse) ? (1.f - ps) * cosineHemispherePdf(wi.z) : 0.f;
    pdf = pd + ps * lobePdf;
  }
  return f;
}

Color Bsdf::eval(const Vec3& wo, const Vec3& wi) const {
  float pdf;
  return evalPdf(wo, wi, pdf);
}

float Bsdf::pdf(const Vec3& wo, const Vec3& wi) const {
  float pdf;
  evalPdf(wo, wi, pdf);
  return pdf;
}

std::optional<BsdfSample> Bsdf::sampleLobes(const Vec3& wo, float uc, const Vec2& u) const {
  if (flags_ == 0) return std::nullopt;
  if (lobe_ == Lobe::SpecularDielectric) return lobeSample(wo, uc, u, 1.f);
  if (!(wo.z > kMinCos)) return std::nullopt;  // opaque: the caller faces wo up; tangent carries nothing
  const float ps = lobe_ == Lobe::None ? 0.f : specularProbability(wo);  // no call for a Lambertian
  BsdfSample s;
  if (uc < ps) {
    if (lobe_ == Lobe::SpecularReflection) return lobeSample(wo, uc / ps, u, ps);
    if (lobe_ == Lobe::Phong) {
      // Half vector from (p+1)/(2 pi) cos^p; reflect wo about it.
      const float cosH = std::pow(u.x, 1.f / (exponent_ + 1.f));
      const float sinH = safeSqrt(1.f - cosH * cosH);
      const float phi = 2.f * kPi * u.y;
      const Vec3 h(sinH * std::cos(phi), sinH * std::sin(phi), cosH);
      s.wi = reflectAbout(wo, h);
    } else {  // Ggx
      s.wi = reflectAbout(wo, sampleGgxVisibleNormal(wo, alpha_, u));
    }
    s.flags = kBsdfReflection | kBsdfGlossy;
  } else {
    s.wi = sampleCosineHemisphere(u);
    s.flags = kBsdfReflection | kBsdfDiffuse;
  }
  return withValue(wo, s);
}

std::optional<BsdfSample> Bsdf::lobeSample(const Vec3& wo, float uc, const Vec2& /*u*/, float prob) const {
  BsdfSample s;
  const float cosO = std::abs(wo.z);
  if (!(cosO > kMinCos)) return std::nullopt;
  if (lobe_ == Lobe::SpecularReflection) {
    s.wi = reflectZ(wo);
    // Mirror: albedo; smooth microfacet coating: Schlick at cos_o.
    const Color F = type_ == MaterialType::Mirror ? ks_ : fresnelSchlick(ks_, cosO);
    s.f = F / cosO;
    s.pdf = prob;
    s.flags = kBsdfReflection | kBsdfSpecular;
    return s;
  }
  // Dielectric: reflect with probability F, refract otherwise; the two weights are then exactly 1 and
  // 1/eta^2 (radiance is compressed into the smaller solid angle on entering the denser medium).
  const float F = fresnelDielectric(wo.z, ior_);
  if (uc < F) {
    s.wi = reflectZ(wo);
    s.f = Color(F / cosO);
    s.pdf = F;
    s.flags = kBsdfReflection | kBsdfSpecular;
    return s;
  }
  float etaRel = 1.f;
  const auto wt = refract(wo, ior_, &etaRel);
  if (!wt) return std::nullopt;  // unreachable: F == 1 under TIR, but keep the guard explicit
  const float cosT = std::abs(wt->z);
  if (!(cosT > kMinCos)) return std::nullopt;
  s.wi = *wt;
  s.f = Color((1.f - F) / (etaRel * etaRel * cosT));
  s.pdf = 1.f - F;
  s.eta = etaRel;
  s.flags = kBsdfTransmission | kBsdfSpecular;
  return s;
}

}  // namespace lucent
