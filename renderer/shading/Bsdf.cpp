#include "renderer/shading/Bsdf.h"

#include <cmath>

#include "renderer/shading/Ggx.h"

namespace lucent {

namespace {

// Below this |cos| a direction is treated as lying in the surface: delta lobes divide by |cos|, and a
// ray exactly tangent carries no energy. 1e-20 is far below anything a float direction produces except
// on purpose, and keeps albedo / |cos| finite (<= 1e20).
constexpr float kMinCos = kBsdfMinCos;
constexpr float kMinAlpha = 1e-3f;

inline Vec3 reflectZ(const Vec3& w) { return {-w.x, -w.y, w.z}; }
using ggx::reflectAbout;
using ggx::schlickWeight;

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

// ---------------------------------------------------------------------------------------------------
// Mixture

float Bsdf::specularProbability(const Vec3& /*wo*/) const {
  switch (lobe_) {
    case Lobe::None: return 0.f;
    case Lobe::Phong: return specWeight_;
    case Lobe::SpecularDielectric:
    case Lobe::SpecularReflection: return 1.f;  // mirror
    case Lobe::Layered: return 0.f;             // (its own mixture, Microfacet.cpp)
  }
  return 0.f;
}

Color Bsdf::diffuseEval(const Vec3& /*wo*/, const Vec3& /*wi*/) const {
  return (flags_ & kBsdfDiffuse) ? kd_ * kInvPi : Color(0.f);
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
    default: return Color(0.f);  // delta lobes
  }
}

Color Bsdf::lobesEvalPdf(const Vec3& wo, const Vec3& wi, float& pdf) const {
  pdf = 0.f;
  if (lobe_ == Lobe::Layered) return layeredEvalPdf(wo, wi, pdf);
  if (!(wo.z > 0.f) || !(wi.z > 0.f) || lobe_ == Lobe::SpecularDielectric) return Color(0.f);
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
  if (lobe_ == Lobe::Layered) return layeredSample(wo, uc, u);
  if (lobe_ == Lobe::SpecularDielectric) return lobeSample(wo, uc, u, 1.f);
  if (!(wo.z > kMinCos)) return std::nullopt;  // opaque: the caller faces wo up; tangent carries nothing
  const float ps = lobe_ == Lobe::None ? 0.f : specularProbability(wo);  // no call for a Lambertian
  BsdfSample s;
  if (uc < ps) {
    if (lobe_ == Lobe::SpecularReflection) return lobeSample(wo, uc / ps, u, ps);
    {
      // Phong: half vector from (p+1)/(2 pi) cos^p; reflect wo about it.
      const float cosH = std::pow(u.x, 1.f / (exponent_ + 1.f));
      const float sinH = safeSqrt(1.f - cosH * cosH);
      const float phi = 2.f * kPi * u.y;
      const Vec3 h(sinH * std::cos(phi), sinH * std::sin(phi), cosH);
      s.wi = reflectAbout(wo, h);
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
    s.f = ks_ / cosO;  // mirror: its albedo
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

// ---------------------------------------------------------------------------------------------------
// Deterministic views for Whitted and the rasterizer

int Bsdf::specularBranches(const Vec3& wo, BsdfSample out[2]) const {
  if (lobe_ == Lobe::Layered) return layeredBranches(wo, out);
  if (lobe_ != Lobe::SpecularReflection && lobe_ != Lobe::SpecularDielectric) return 0;
  if (flags_ == 0) return 0;
  int n = 0;
  // The two ends of the lobe choice give reflection and (for a dielectric) refraction, each with its
  // discrete probability; f |cos| then is the branch's share.
  for (float uc : {0.f, kOneMinusEpsilon}) {
    std::optional<BsdfSample> s = lobeSample(wo, uc, Vec2(0.5f), 1.f);
    if (!s || (n == 1 && s->isTransmission() == out[0].isTransmission())) continue;
    s->pdf = 1.f;
    out[n++] = *s;
    if (lobe_ == Lobe::SpecularReflection) break;
  }
  return n;
}

Color Bsdf::albedo(const Vec3& wo, bool withSpecular) const {
  switch (lobe_) {
    case Lobe::None: return kd_;
    // Real-Time Rendering's normalized Blinn-Phong reflects about ks (bsdf_test bounds the error).
    case Lobe::Phong: return kd_ + ks_;
    case Lobe::SpecularReflection: return withSpecular ? ks_ : Color(0.f);
    case Lobe::SpecularDielectric: return withSpecular ? Color(1.f) : Color(0.f);
    case Lobe::Layered: return layeredAlbedo(wo, withSpecular, nullptr);
  }
  return Color(0.f);
}

float Bsdf::diffuseAlbedoFactor(const Vec3& wo) const {
  if (lobe_ == Lobe::Layered) {
    float d = 0.f;
    layeredAlbedo(wo, false, &d);
    return d;
  }
  return (flags_ & kBsdfDiffuse) ? 1.f : 0.f;
}

Color Bsdf::evalSplit(const Vec3& wo, const Vec3& wi, float& d, float minAlpha) const {
  d = 0.f;
  if (!(wo.z > 0.f) || !(wi.z > 0.f)) return Color(0.f);
  if (lobe_ == Lobe::Layered) {
    float pdf;
    return layeredEvalPdf(wo, wi, pdf, minAlpha, &d);
  }
  if (flags_ & kBsdfDiffuse) d = kInvPi;
  float pdf;
  return lobeEvalPdf(wo, wi, pdf);
}

}  // namespace lucent
