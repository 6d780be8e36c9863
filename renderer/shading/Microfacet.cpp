// The microfacet material: glTF 2.0's metallic-roughness BSDF (appendix B) with KHR_materials_ior,
// _specular, _transmission and _clearcoat, made energy-conserving.
//
// f = cosine lobe + GGX reflection + clear coat + rough glass, where
// - GGX reflection: F D V with Smith's separable V (the spec's), F the blend of the metal's Schlick
//   term (F0 = base colour, F90 = 1) and the opaque dielectric's F0 + (F90 - F0) w(wo.h) (F0 =
//   ((ior-1)/(ior+1))^2 specularColor specular, F90 = specular) by their shares m and (1-m)(1-t). The
//   dielectric's w is the shape of the exact Fresnel term at its ior, (Fr - Fr(1)) / (1 - Fr(1)), where
//   the spec's appendix B writes Schlick's (1 - wo.h)^5 as its stated approximation: at ior 1.5 the true
//   term is 0.089 at 60 degrees where Schlick's is 0.070, and its cosine average 0.092 where Schlick's
//   is 0.086 (Cycles' Principled v1 and v2, OpenPBR and pbrt-v4 use the exact curve, as this BSDF's own
//   rough glass does; with ior 1.5 and no specular extension both are F0 0.04 at normal incidence).
// - Its multiple scattering, which single-scattering GGX drops (a third of a rough gold sphere's light):
//   Kulla & Conty 2017's lobe Fms (1 - E(mu_o)) (1 - E(mu_i)) / (pi (1 - Eavg)), E the lobe's albedo
//   with F = 1 (GgxTables), whose albedo is exactly 1 - E(mu_o); Fms = Favg^2 Eavg / (1 - Favg (1 -
//   Eavg)) per channel with Favg the Fresnel's cosine-weighted average, so a coloured metal saturates
//   as its interreflections do.
// - The diffuse base under the dielectric's reflection by albedo scaling (OpenPBR, Blender 4's
//   Principled): kd/pi (1 - Es(mu_o)) (1 - Es(mu_i)) / (1 - Es_avg), Es the dielectric reflection's whole
//   albedo (its F0's largest channel, as the spec's max_value). Symmetric in mu_o, mu_i (reciprocal),
//   and its albedo is exactly kd (1 - Es(mu_o)): a white dielectric reflects Es + (1 - Es) = 1.
//   The diffuse base is cosine-sampled; the compensation lobe by its own mu distribution
//   (ggx::MsSampler), so a compensation sample's weight does not swing with 1 - E(mu_i) (at roughness
//   0.1 near the horizon, where the lobe lies, cosine samples swung by 20x).
// - Clear coat (ior 1.5, F0 0.04, the exact Fresnel curve as the base dielectric's): its own GGX and
//   compensation over everything; the base's cosine lobe is attenuated by k(mu_o) k(mu_i) / N with
//   k = 1 - C (C the coat's albedo) and N normalizing each term exactly (a quadrature at construction),
//   so its albedo is the uncoated one times k(mu_o); the
//   base's GGX lobes (and the glass) by k(mu_o), as OpenPBR layers: exact in energy, though not
//   reciprocal (a symmetric sqrt(k(mu_o) k(mu_i)) gains up to 12 % on a rough coated metal at grazing
//   angles, where most of the lobe leaves towards larger mu_i and a smaller coat reflection).
// - Rough glass (Walter et al. 2007 with the exact Fresnel, the transmission tinted by the base colour,
//   radiance scaled by 1/eta^2), normalized by its own albedo (Turquin 2019; Blender 4's Cycles does the
//   same for glass): its multiple scattering is restored in proportion to the single scattering. Seen
//   from inside, a transmissive microfacet is that glass alone.
// Lobes are sampled in proportion to their albedo at mu_o, so a lobe carrying little energy (the
// compensation of a fairly smooth metal) is rarely sampled, and a sample's weight stays near the
// material's albedo.
#include <cmath>

#include "renderer/shading/Bsdf.h"
#include "renderer/shading/Ggx.h"

namespace lucent {

namespace {

constexpr float kMinAlpha = 1e-3f;
constexpr float kCoatF0 = 0.04f;
constexpr float kCoatIor = 1.5f;  // KHR_materials_clearcoat's: F0 = 0.04

// The coat's Fresnel shape, as the dielectric base's: the exact curve at ior 1.5 from 0 to 1.
inline float coatShape(float c) {
  return std::clamp((fresnelDielectric(c, kCoatIor) - kCoatF0) * (1.f / (1.f - kCoatF0)), 0.f, 1.f);
}
inline float coatFresnel(float c) { return kCoatF0 + (1.f - kCoatF0) * coatShape(c); }
constexpr float kMinCos = kBsdfMinCos;

float alphaOf(float roughness) { return roughness == 0.f ? 0.f : std::max(roughness * roughness, kMinAlpha); }

// Kulla-Conty's Fresnel-average factor of the compensation lobe: the energy that reaches the viewer
// after 2, 3, ... bounces between microfacets, each bounce keeping Favg and escaping with Eavg, over
// what the F = 1 lobe carries (1 - Eavg). Favg = 2 int F mu dmu = F0 + (F90 - F0) wAvg, wAvg the
// weight's average (1 / 21 for Schlick's).
float fmsFactor(float f0, float f90, float wAvg, float eAvg) {
  const float fAvg = f0 + (f90 - f0) * wAvg;
  const float d = 1.f - fAvg * (1.f - eAvg);
  return d > 0.f ? fAvg * fAvg * eAvg / d : 0.f;
}
Color fmsFactor(const Color& f0, const Color& f90, float wAvg, float eAvg) {
  return {fmsFactor(f0.x, f90.x, wAvg, eAvg), fmsFactor(f0.y, f90.y, wAvg, eAvg), fmsFactor(f0.z, f90.z, wAvg, eAvg)};
}

// E and Ew at mu, from the table row; the smooth interface's exactly (E = 1, Ew = (1 - mu)^5).
inline void lookup(const ggx::Row& row, bool smooth, float mu, float& e, float& ew) {
  if (smooth) {
    e = 1.f;
    ew = ggx::schlickWeight(mu);
  } else {
    row.lookup(mu, e, ew);
  }
}

// Gauss-Legendre nodes and weights on [0, 1], 16 points: exact for polynomials of degree 31.
constexpr float kGlX[16] = {0.0052995325f, 0.0277124885f, 0.0671843988f, 0.1222977958f, 0.1910618778f, 0.2709916112f,
                            0.3591982246f, 0.4524937451f, 0.5475062549f, 0.6408017754f, 0.7290083888f, 0.8089381222f,
                            0.8777022042f, 0.9328156012f, 0.9722875115f, 0.9947004675f};
constexpr float kGlW[16] = {0.0135762297f, 0.0311267620f, 0.0475792558f, 0.0623144856f, 0.0747979944f, 0.0845782597f,
                            0.0913017075f, 0.0947253052f, 0.0947253052f, 0.0913017075f, 0.0845782597f, 0.0747979944f,
                            0.0623144856f, 0.0475792558f, 0.0311267620f, 0.0135762297f};

// The GGX reflection of wo into wi about their half vector h (both above): D V, and the pdf of the
// visible-normal sampling of wi.
inline float ggxReflection(const Vec3& wo, const Vec3& wi, float hz, float alpha, float& pdf) {
  const float D = ggx::D(hz, alpha);
  const float sO = ggx::S(wo.z, alpha);
  pdf = D / (2.f * (wo.z + sO));  // G1(wo) D (wo.h) / cos_o, times 1 / (4 wo.h)
  return D / ((wi.z + ggx::S(wi.z, alpha)) * (wo.z + sO));
}

}  // namespace

// ---------------------------------------------------------------------------------------------------
// The compensation lobe's mu distribution (GgxTables.h: MsSampler)

namespace ggx {

namespace {

struct MsCdf {
  float c[kRoughnessNodes][kMuNodes];
  MsCdf() {
    for (int j = 0; j < kRoughnessNodes; ++j) {
      double acc = 0.0;
      c[j][0] = 0.f;
      double cum[kMuNodes] = {0.0};
      for (int i = 0; i + 1 < kMuNodes; ++i) {
        const double a = double(i) / (kMuNodes - 1), b = double(i + 1) / (kMuNodes - 1);
        const double fa = std::max(0.0, 1.0 - double(kAlbedo[2 * (j * kMuNodes + i)]));
        const double fb = std::max(0.0, 1.0 - double(kAlbedo[2 * (j * kMuNodes + i + 1)]));
        // int_a^b (fa + (fb - fa) (x - a) / (b - a)) 4 x^3 dx
        const double b4a4 = std::pow(b, 4) - std::pow(a, 4);
        acc += fa * b4a4 + (fb - fa) / (b - a) * (0.8 * (std::pow(b, 5) - std::pow(a, 5)) - a * b4a4);
        cum[i + 1] = acc;
      }
      for (int i = 1; i < kMuNodes; ++i) c[j][i] = acc > 0.0 ? float(cum[i] / acc) : float(i) / (kMuNodes - 1);
      c[j][kMuNodes - 1] = 1.f;
    }
  }
};

// Built once, on first use (thread-safe), from the checked-in albedo table.
const MsCdf& msCdf() {
  static const MsCdf table;
  return table;
}

}  // namespace

MsSampler MsSampler::of(const Row& row) {
  const MsCdf& t = msCdf();
  return {t.c[row.j], t.c[row.j + 1], row.t};
}

float MsSampler::sample(float u) const {
  int lo = 0, hi = kMuNodes - 1;  // cdf(lo) <= u < cdf(hi)
  while (hi - lo > 1) {
    const int mid = (lo + hi) >> 1;
    (cdf(mid) <= u ? lo : hi) = mid;
  }
  const float m = cdf(lo + 1) - cdf(lo);
  const float v = m > 0.f ? std::clamp((u - cdf(lo)) / m, 0.f, 1.f) : 0.5f;
  const float a = float(lo) / (kMuNodes - 1), b = float(lo + 1) / (kMuNodes - 1);
  const float a4 = sqr(sqr(a)), b4 = sqr(sqr(b));
  const float x = std::sqrt(std::sqrt(a4 + v * (b4 - a4)));
  return std::min(x * x, 1.f);
}

float MsSampler::density(float mu) const {
  const float x = std::sqrt(std::clamp(mu, 0.f, 1.f));
  const int i = std::min(int(x * float(kMuNodes - 1)), kMuNodes - 2);
  const float a = float(i) / (kMuNodes - 1), b = float(i + 1) / (kMuNodes - 1);
  const float m = cdf(i + 1) - cdf(i);
  // p_x = m 4 x^3 / (b^4 - a^4) on the interval; dOmega = 2 x dx dphi.
  return m * x * x / (kPi * (sqr(sqr(b)) - sqr(sqr(a))));
}

}  // namespace ggx

// The table values at one direction, |cos| = mu (outside).
struct Bsdf::Terms {
  float e = 1.f, ew = 0.f;    // base GGX: albedo with F = 1, Schlick weight
  float ed = 0.f;             // base GGX with the dielectric's Fresnel shape
  float esd = 0.f;            // the dielectric reflection's albedo (diffuse weight 1 - esd)
  float ce = 1.f, cew = 0.f;  // coat GGX: F = 1, the Fresnel shape
  float k = 1.f;              // 1 - coat albedo
};

Color Bsdf::baseFresnel(float c) const {
  const Layer& L = layer_;
  Color F = L.f0 + L.fMetal * ggx::schlickWeight(c);
  if (L.dF90 > 0.f) F += L.fDiel * dielectricShape(c);
  return F;
}

Color Bsdf::glassFresnel(float c, bool inside, float& fm) const {
  const Layer& L = layer_;
  if (inside) {
    fm = fresnelDielectric(c, 1.f / ior_);
    return Color(fm);
  }
  const float w = dielectricShape(c);
  fm = L.gF0m + (L.gF90 - L.gF0m) * w;
  return L.gF0 + (L.gF90 - L.gF0) * w;
}

float Bsdf::glassNorm(float mu, bool inside) const {
  const Layer& L = layer_;
  if (alpha_ == 0.f) return 1.f;
  if (inside) return ggx::glassAlbedo(mu, L.rough, ior_, true);
  float q[4];
  ggx::glassParts(mu, L.rough, ior_, q);
  const float e = L.gF0m * q[0] + (L.gF90 - L.gF0m) * q[1] + (1.f - L.gF0m) * q[2] - (L.gF90 - L.gF0m) * q[3];
  return e > 1e-6f ? e : 1.f;
}

Bsdf::Terms Bsdf::terms(float mu) const {
  Terms t;
  const Layer& L = layer_;
  lookup(L.row, alpha_ == 0.f, mu, t.e, t.ew);
  t.e = std::min(t.e, 1.f);
  if (L.dF90 > 0.f) t.ed = alpha_ == 0.f ? dielectricShape(mu) : L.drow.lookup(mu);
  t.esd = L.dF0 * t.e + (L.dF90 - L.dF0) * t.ed + L.dFms * (1.f - t.e);
  if (L.coat > 0.f) {
    float schlick;
    lookup(L.coatRow, L.coatAlpha == 0.f, mu, t.ce, schlick);
    t.cew = L.coatAlpha == 0.f ? coatShape(mu) : L.coatDrow.lookup(mu);
    t.k = 1.f - L.coat * (kCoatF0 * t.ce + (1.f - kCoatF0) * t.cew + L.coatFms * (1.f - t.ce));
  }
  return t;
}

Bsdf Bsdf::microfacet(const MicrofacetParams& p) {
  Bsdf b;
  Layer& L = b.layer_;
  b.type_ = MaterialType::Microfacet;
  b.lobe_ = Lobe::Layered;
  const float m = std::clamp(p.metallic, 0.f, 1.f);
  const float r = std::clamp(p.roughness, 0.f, 1.f);
  const float t = std::clamp(p.transmission, 0.f, 1.f);
  const float spec = std::clamp(p.specular, 0.f, 1.f);
  const float ior = std::isfinite(p.ior) && p.ior >= 1.f ? p.ior : 1.5f;
  const Color base = glm::clamp(p.base, Color(0.f), Color(1.f));
  b.metallic_ = m;
  b.ior_ = ior;
  b.alpha_ = alphaOf(r);
  const bool smooth = b.alpha_ == 0.f;
  L.rough = r;
  L.row = ggx::Row::at(r);
  const float eAvg = smooth ? 1.f : L.row.eAvg;

  const float opaque = (1.f - m) * (1.f - t);
  const float shapeF0 = sqr((ior - 1.f) / (ior + 1.f));
  const Color dF0 = glm::min(shapeF0 * glm::clamp(p.specularColor, Color(0.f), Color(1e4f)), Color(1.f)) * spec;
  b.kd_ = base * opaque;
  L.f0 = m * base + opaque * dF0;
  L.fMetal = m * (Color(1.f) - base);
  L.fDiel = opaque * (Color(spec) - dF0);
  b.ks_ = L.f0;
  // The dielectric's reflection energy under which the diffuse base sits (none without a base).
  L.dF0 = opaque > 0.f ? maxComponent(dF0) : 0.f;
  L.dF90 = opaque > 0.f ? spec : 0.f;
  L.shapeF0 = shapeF0;
  L.shapeNorm = shapeF0 < 1.f ? 1.f / (1.f - shapeF0) : 0.f;
  if (L.dF90 > 0.f) L.drow = ggx::DielectricRow::at(L.row, ior);
  const float shapeAvg = L.drow.shapeAvg;
  const float edAvg = smooth ? shapeAvg : L.drow.avg;
  const bool ms = !smooth && 1.f - eAvg > 1e-5f;
  if (ms) {
    L.fms = m * fmsFactor(base, Color(1.f), 1.f / 21.f, eAvg) + opaque * fmsFactor(dF0, Color(spec), shapeAvg, eAvg);
    L.msNorm = kInvPi / (1.f - eAvg);
  }
  L.dFms = ms && L.dF90 > 0.f ? fmsFactor(L.dF0, spec, shapeAvg, eAvg) : 0.f;
  const float esdAvg = L.dF0 * eAvg + (L.dF90 - L.dF0) * edAvg + L.dFms * (1.f - eAvg);
  L.diffNorm = esdAvg < 1.f - 1e-6f ? kInvPi / (1.f - esdAvg) : 0.f;
  if (L.diffNorm == 0.f) b.kd_ = Color(0.f);  // a reflection of albedo 1 leaves nothing to the base

  L.glass = (1.f - m) * t;
  L.tint = base;
  // KHR_materials_specular on the glass (the extension's fresnel_mix over the transmission as over the
  // diffuse): F = F0 + (F90 - F0) w, the transmission weighted by 1 - max(F); by default F is the
  // exact Fresnel term itself.
  L.gF0 = dF0;
  L.gF0m = maxComponent(dF0);
  L.gF90 = spec;

  if (p.clearcoat > 0.f) {
    L.coat = std::min(p.clearcoat, 1.f);
    L.coatRough = std::clamp(p.clearcoatRoughness, 0.f, 1.f);
    L.coatAlpha = alphaOf(L.coatRough);
    L.coatRow = ggx::Row::at(L.coatRough);
    L.coatDrow = ggx::DielectricRow::at(L.coatRow, kCoatIor);
    const bool cSmooth = L.coatAlpha == 0.f;
    const float cAvg = cSmooth ? 1.f : L.coatRow.eAvg;
    if (!cSmooth && 1.f - cAvg > 1e-5f) {
      L.coatFms = fmsFactor(kCoatF0, 1.f, L.coatDrow.shapeAvg, cAvg);
      L.coatMsNorm = kInvPi / (1.f - cAvg);
    }
    // The coat's attenuation k = 1 - C of each separable term h(mu_o) h(mu_i) of the cosine lobe,
    // normalized by N = int h k mu / int h mu, keeps that term's albedo h-weighted times k(mu_o) exactly.
    double dk = 0, d1 = 0, mk = 0, m1 = 0;
    for (int i = 0; i < 16; ++i) {
      const Terms tm = b.terms(kGlX[i]);
      const double w = double(kGlW[i]) * kGlX[i];
      d1 += w * (1.0 - tm.esd), dk += w * (1.0 - tm.esd) * tm.k;
      m1 += w * (1.0 - tm.e), mk += w * (1.0 - tm.e) * tm.k;
    }
    L.coatDiffK = dk > 0.0 ? float(d1 / dk) : 0.f;
    L.coatMsK = mk > 0.0 ? float(m1 / mk) : 0.f;
  }

  // Flags: which kinds of lobes exist (the kernels decide on NEE and on the events they count).
  b.flags_ = kBsdfReflection;
  // (The compensation lobes are cosine-sampled but belong to the reflections: glossy.)
  if (maxComponent(b.kd_) > 0.f) b.flags_ |= kBsdfDiffuse;
  if (maxComponent(L.fms) > 0.f || L.coatFms > 0.f) b.flags_ |= kBsdfGlossy;
  const bool reflects = maxComponent(L.f0 + L.fMetal + L.fDiel) > 0.f || L.glass > 0.f;
  if (reflects) b.flags_ |= smooth ? kBsdfSpecular : kBsdfGlossy;
  if (L.glass > 0.f) b.flags_ |= kBsdfTransmission;
  if (L.coat > 0.f) b.flags_ |= L.coatAlpha == 0.f ? kBsdfSpecular : kBsdfGlossy;
  b.exponent_ = smooth ? 1e6f : std::clamp(2.f / (b.alpha_ * b.alpha_) - 2.f, 0.f, 1e6f);
  return b;
}

// Sampling weights of the cosine lobe (diffuse base, the coat's compensation), the GGX reflection, the
// coat, the glass and the base's compensation (sampled by its own mu distribution, ggx::MsSampler) at wo
// (outside): each lobe's albedo there (the glass's is about 1 by its normalization).
void Bsdf::lobeWeights(const Terms& o, float w[kLobes]) const {
  const Layer& L = layer_;
  w[0] = maxComponent(kd_) * (1.f - o.esd) * o.k + L.coat * L.coatFms * (1.f - o.ce);
  w[1] = maxComponent(L.f0 * o.e + L.fMetal * o.ew + L.fDiel * o.ed) * o.k;
  w[2] = L.coat * (kCoatF0 * o.ce + (1.f - kCoatF0) * o.cew);
  w[3] = L.glass * o.k;
  w[4] = maxComponent(L.fms) * (1.f - o.e) * o.k;
  float sum = 0.f;
  for (int i = 0; i < kLobes; ++i) sum += w[i];
  const float inv = sum > 0.f ? 1.f / sum : 0.f;
  for (int i = 0; i < kLobes; ++i) w[i] *= inv;
}

Color Bsdf::layeredEvalPdf(Vec3 wo, Vec3 wi, float& pdf, float minAlpha, float* diffuse) const {
  pdf = 0.f;
  const Layer& L = layer_;
  const bool glass = L.glass > 0.f;
  // Seen from inside (only a transmissive material is): mirror the frame so that wo is above, and
  // cross the interface with 1/eta.
  const bool inside = wo.z < 0.f && glass;
  if (inside) wo.z = -wo.z, wi.z = -wi.z;
  if (!(wo.z > 0.f) || !(std::fabs(wi.z) > 0.f)) return Color(0.f);
  if (wi.z < 0.f && !glass) return Color(0.f);
  const float alpha = std::max(alpha_, minAlpha);
  const float eta = inside ? 1.f / ior_ : ior_;

  float w[kLobes] = {0.f, 0.f, 0.f, 1.f, 0.f};
  Terms o, i;
  if (!inside) {
    o = terms(wo.z);
    lobeWeights(o, w);
  }
  const float glassShare = inside ? 1.f : L.glass;
  const float eGlass = glass ? glassNorm(wo.z, inside) : 1.f;

  if (wi.z < 0.f) {
    // Transmission through the rough glass (a smooth one is a delta lobe: nothing to evaluate).
    if (!(alpha > 0.f)) return Color(0.f);
    Vec3 h = glm::normalize(wo + eta * wi);
    if (h.z < 0.f) h = -h;
    const float oh = glm::dot(wo, h), ih = glm::dot(wi, h);
    if (!(oh > 0.f) || !(ih < 0.f) || !(h.z > 0.f)) return Color(0.f);  // a back-facing microfacet
    float F;
    glassFresnel(oh, inside, F);
    if (!(F < 1.f)) return Color(0.f);
    const float denom = ih + oh / eta;
    const float d2 = denom * denom;
    if (!(d2 > 0.f)) return Color(0.f);
    const float D = ggx::D(h.z, alpha);
    const float G = ggx::G1(wo.z, alpha) * ggx::G1(wi.z, alpha);
    const float ft = D * G * (1.f - F) * std::fabs(ih * oh) / (wo.z * std::fabs(wi.z) * d2) / (eta * eta);
    pdf = w[3] * ggx::visibleNormalPdf(wo, h, alpha) * std::fabs(ih) / d2 * (1.f - F);
    return L.tint * (glassShare * o.k * ft / eGlass);
  }

  Color f(0.f);
  float p = 0.f;
  const Vec3 h = glm::normalize(wo + wi);
  const float oh = glm::dot(wo, h);
  if (!inside) {
    i = terms(wi.z);
    // The cosine lobe: diffuse base, compensation, the coat's compensation.
    const float kk = o.k * i.k;
    const float dw = (1.f - o.esd) * (1.f - i.esd) * L.diffNorm * L.coatDiffK * kk;
    const Color cosLobe = L.fms * ((1.f - o.e) * (1.f - i.e) * L.msNorm * L.coatMsK * kk) +
                          Color(L.coat * L.coatFms * (1.f - o.ce) * (1.f - i.ce) * L.coatMsNorm);
    if (diffuse) {
      *diffuse = dw;
      f = cosLobe;
    } else {
      f = kd_ * dw + cosLobe;
    }
    p = w[0] * cosineHemispherePdf(wi.z);
    if (w[4] > 0.f) p += w[4] * ggx::MsSampler::of(L.row).density(wi.z);
    if (alpha > 0.f && oh > 0.f) {
      float lobePdf;
      const float dv = ggxReflection(wo, wi, h.z, alpha, lobePdf);
      const Color F = baseFresnel(oh);
      f += F * (dv * o.k);
      p += w[1] * lobePdf;
      if (glass) {
        float fm;
        const Color Fg = glassFresnel(oh, false, fm);
        p += w[3] * fm * lobePdf;
        f += Fg * (glassShare * dv * o.k / eGlass);
      }
    }
    const float coatAlpha = std::max(L.coatAlpha, minAlpha);
    if (L.coat > 0.f && coatAlpha > 0.f && oh > 0.f) {
      float lobePdf;
      const float dv = ggxReflection(wo, wi, h.z, coatAlpha, lobePdf);
      f += Color(L.coat * coatFresnel(oh) * dv);
      p += w[2] * lobePdf;
    }
  } else if (alpha > 0.f && oh > 0.f) {
    // The glass's reflection from inside (total internal reflection included).
    float lobePdf;
    const float dv = ggxReflection(wo, wi, h.z, alpha, lobePdf);
    const float F = fresnelDielectric(oh, eta);
    f = Color(F * dv / eGlass);
    p = F * lobePdf;
  }
  if (hasNonSpecular()) pdf = p;
  return f;
}

std::optional<BsdfSample> Bsdf::layeredSample(Vec3 wo, float uc, const Vec2& u) const {
  const Layer& L = layer_;
  const bool glass = L.glass > 0.f;
  const bool inside = wo.z < 0.f && glass;
  const Vec3 woOrig = wo;
  if (inside) wo.z = -wo.z;
  if (!(wo.z > kMinCos)) return std::nullopt;
  const float eta = inside ? 1.f / ior_ : ior_;
  float w[kLobes] = {0.f, 0.f, 0.f, 1.f, 0.f};
  Terms o;
  if (!inside) {
    o = terms(wo.z);
    lobeWeights(o, w);
  }
  int lobe = -1;
  for (int k = 0; k < kLobes; ++k) {
    if (uc < w[k]) {
      lobe = k;
      break;
    }
    uc -= w[k];
  }
  if (lobe < 0) {  // rounding past the last lobe: take the largest
    lobe = int(std::max_element(w, w + kLobes) - w);
    uc = 0.5f * w[lobe];
  }
  const float prob = w[lobe];
  if (!(prob > 0.f)) return std::nullopt;
  uc = std::min(uc / prob, kOneMinusEpsilon);  // reused for the glass's reflect / refract choice

  BsdfSample s;
  const auto unmirror = [&](Vec3 v) { return inside ? Vec3(v.x, v.y, -v.z) : v; };
  // A delta reflection: every smooth reflecting lobe sends wo to the mirror direction, so their weights
  // and probabilities add up (a lower-variance estimate than the chosen lobe's alone).
  const auto deltaReflection = [&]() -> std::optional<BsdfSample> {
    BsdfSample r;
    Color weight(0.f);
    float pr = 0.f;
    float F = 0.f;
    const Color Fg = glass ? glassFresnel(wo.z, inside, F) : Color(0.f);
    if (!inside) {
      if (alpha_ == 0.f) {
        weight += baseFresnel(wo.z) * o.k;
        pr += w[1];
        if (glass) weight += Fg * (L.glass * o.k), pr += w[3] * F;
      }
      if (L.coat > 0.f && L.coatAlpha == 0.f)
        weight += Color(L.coat * coatFresnel(wo.z)), pr += w[2];
    } else {
      weight = Color(F);
      pr = F;
    }
    if (!(pr > 0.f) || !(maxComponent(weight) > 0.f)) return std::nullopt;
    r.wi = unmirror(Vec3(-wo.x, -wo.y, wo.z));
    r.f = weight / wo.z;
    r.pdf = pr;
    r.flags = kBsdfReflection | kBsdfSpecular;
    return r;
  };

  if (lobe == 0) {
    s.wi = sampleCosineHemisphere(u);
    s.flags = kBsdfReflection | (flags_ & kBsdfDiffuse ? kBsdfDiffuse : kBsdfGlossy);
  } else if (lobe == 4) {
    const float mu = ggx::MsSampler::of(L.row).sample(u.x);
    const float s2 = safeSqrt(1.f - mu * mu), phi = 2.f * kPi * u.y;
    s.wi = Vec3(s2 * std::cos(phi), s2 * std::sin(phi), mu);
    s.flags = kBsdfReflection | kBsdfGlossy;
  } else if (lobe == 1 || lobe == 2) {
    const float alpha = lobe == 1 ? alpha_ : L.coatAlpha;
    const std::uint8_t coat = lobe == 2 ? kBsdfCoat : 0;
    if (alpha == 0.f) {
      std::optional<BsdfSample> r = deltaReflection();
      if (r) r->flags |= coat;
      return r;
    }
    s.wi = ggx::reflectAbout(wo, ggx::sampleVisibleNormal(wo, alpha, u));
    s.flags = kBsdfReflection | kBsdfGlossy | coat;
  } else {
    // The glass: reflect with probability F(wo.h), refract otherwise.
    if (alpha_ == 0.f) {
      float F;
      glassFresnel(wo.z, inside, F);
      if (uc < F) return deltaReflection();
      float etaRel = 1.f;
      const auto wt = refract(wo, eta, &etaRel);
      if (!wt || !(std::fabs(wt->z) > kMinCos)) return std::nullopt;
      const float share = inside ? 1.f : L.glass * o.k;
      s.wi = unmirror(*wt);
      s.f = L.tint * (share * (1.f - F) / (eta * eta * std::fabs(wt->z)));
      s.pdf = prob * (1.f - F);
      s.eta = eta;
      s.flags = kBsdfTransmission | kBsdfSpecular;
      return s;
    }
    const Vec3 h = ggx::sampleVisibleNormal(wo, alpha_, u);
    const float oh = glm::dot(wo, h);
    float F;
    glassFresnel(oh, inside, F);
    if (uc < F) {
      s.wi = ggx::reflectAbout(wo, h);
      s.flags = kBsdfReflection | kBsdfGlossy;
    } else {
      // wt = -wo / eta + (oh / eta - cos_t) h
      const float ct2 = 1.f - (1.f - oh * oh) / (eta * eta);
      if (!(ct2 > 0.f)) return std::nullopt;
      s.wi = glm::normalize(-wo / eta + (oh / eta - std::sqrt(ct2)) * h);
      if (!(s.wi.z < 0.f)) return std::nullopt;
      s.flags = kBsdfTransmission | kBsdfGlossy;
      s.eta = eta;
    }
  }
  if (s.flags & kBsdfReflection && !(s.wi.z > 0.f)) return std::nullopt;
  s.wi = unmirror(s.wi);
  s.f = layeredEvalPdf(woOrig, s.wi, s.pdf);
  if (!(s.pdf > 0.f) || !(maxComponent(s.f) > 0.f)) return std::nullopt;
  return s;
}

int Bsdf::layeredBranches(Vec3 wo, BsdfSample out[2]) const {
  const Layer& L = layer_;
  const bool glass = L.glass > 0.f;
  const bool inside = wo.z < 0.f && glass;
  if (inside) wo.z = -wo.z;
  if (!(wo.z > kMinCos)) return 0;
  const float eta = inside ? 1.f / ior_ : ior_;
  const Terms o = inside ? Terms{} : terms(wo.z);
  float F = 0.f;
  const Color Fg = glass ? glassFresnel(wo.z, inside, F) : Color(0.f);
  Color refl(0.f), trans(0.f);
  if (inside) {
    refl = Fg;
  } else {
    if (alpha_ == 0.f) refl += baseFresnel(wo.z) * o.k + Fg * (L.glass * o.k);
    if (L.coat > 0.f && L.coatAlpha == 0.f) refl += Color(L.coat * coatFresnel(wo.z));
  }
  if (glass && alpha_ == 0.f) trans = L.tint * ((inside ? 1.f : L.glass * o.k) * (1.f - F) / (eta * eta));
  int n = 0;
  const auto unmirror = [&](Vec3 v) { return inside ? Vec3(v.x, v.y, -v.z) : v; };
  if (maxComponent(refl) > 0.f) {
    BsdfSample& s = out[n++];
    s = BsdfSample{};
    s.wi = unmirror(Vec3(-wo.x, -wo.y, wo.z));
    s.f = refl / wo.z;
    s.pdf = 1.f;
    s.flags = kBsdfReflection | kBsdfSpecular;
  }
  if (maxComponent(trans) > 0.f) {
    float etaRel = 1.f;
    if (const auto wt = refract(wo, eta, &etaRel); wt && std::fabs(wt->z) > kMinCos) {
      BsdfSample& s = out[n++];
      s = BsdfSample{};
      s.wi = unmirror(*wt);
      s.f = trans / std::fabs(wt->z);
      s.pdf = 1.f;
      s.eta = eta;
      s.flags = kBsdfTransmission | kBsdfSpecular;
    }
  }
  return n;
}

Color Bsdf::layeredAlbedo(const Vec3& woIn, bool withSpecular, float* diffuse) const {
  const Layer& L = layer_;
  const bool glass = L.glass > 0.f;
  const bool inside = woIn.z < 0.f && glass;
  const float mu = std::min(std::fabs(woIn.z), 1.f);
  if (diffuse) *diffuse = 0.f;
  if (!inside && !(woIn.z > 0.f)) return Color(0.f);
  // The glass splits its (normalized) albedo between reflection and (tinted) transmission: the smooth
  // interface by its Fresnel term at mu, a rough one from inside by the table of its reflected
  // fraction, from outside by the integrals of its Fresnel term's parts.
  Color glassAlbedo(0.f);
  if (glass) {
    float fm;
    if (alpha_ == 0.f) {
      const Color r = glassFresnel(mu, inside, fm);
      glassAlbedo = r + (1.f - fm) * L.tint;
    } else if (inside) {
      const float F = ggx::glassAlbedo(mu, L.rough, ior_, true, ggx::kGlassReflected);
      glassAlbedo = Color(F) + (1.f - F) * L.tint;
    } else {
      float q[4];
      ggx::glassParts(mu, L.rough, ior_, q);
      const Color r = L.gF0 * q[0] + (Color(L.gF90) - L.gF0) * q[1];
      const float t = (1.f - L.gF0m) * q[2] - (L.gF90 - L.gF0m) * q[3];
      glassAlbedo = (r + std::max(t, 0.f) * L.tint) / glassNorm(mu, false);
    }
  }
  const bool glassCounts = alpha_ > 0.f || withSpecular;
  if (inside) return glassCounts ? glassAlbedo : Color(0.f);
  const Terms o = terms(mu);
  const float d = (1.f - o.esd) * o.k;
  if (diffuse) *diffuse = d;
  Color a = kd_ * d + L.fms * ((1.f - o.e) * o.k) + Color(L.coat * L.coatFms * (1.f - o.ce));
  if (alpha_ > 0.f || withSpecular) a += (L.f0 * o.e + L.fMetal * o.ew + L.fDiel * o.ed) * o.k;
  if (glassCounts) a += glassAlbedo * (L.glass * o.k);
  if (L.coat > 0.f && (L.coatAlpha > 0.f || withSpecular))
    a += Color(L.coat * (kCoatF0 * o.ce + (1.f - kCoatF0) * o.cew));
  return a;
}

}  // namespace lucent
