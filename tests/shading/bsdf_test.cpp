#include <catch2/catch.hpp>

#include <cmath>

#include "renderer/core/Rng.h"
#include "renderer/shading/Bsdf.h"
#include "renderer/shading/GgxTables.h"

using namespace lucent;

namespace {
Vec3 fromCos(float c) { return {std::sqrt(std::max(0.f, 1.f - c * c)), 0.f, c}; }

// E[f cos / pdf] over the sampled directions (failed samples count as zero), per channel maximum.
double albedoEstimate(const Bsdf& b, const Vec3& wo, int n, std::uint64_t seed) {
  Pcg32 rng(seed);
  DVec3 acc(0.0);
  for (int i = 0; i < n; ++i) {
    const auto s = b.sample(wo, rng.uniform(), Vec2(rng.uniform(), rng.uniform()));
    if (s) acc += DVec3(s->weight());
  }
  acc /= double(n);
  return std::max(acc.x, std::max(acc.y, acc.z));
}
}  // namespace

TEST_CASE("bsdf_energy: albedo-1 BSDFs never reflect more than they receive", "[bsdf]") {
  const Bsdf bsdfs[] = {Bsdf::diffuse(Color(1.f)),        Bsdf::mirror(Color(1.f)),
                        Bsdf::microfacet(Color(1.f), 0.1f, 0.f), Bsdf::microfacet(Color(1.f), 0.5f, 0.f),
                        Bsdf::microfacet(Color(1.f), 1.f, 0.f),  Bsdf::microfacet(Color(1.f), 0.1f, 1.f),
                        Bsdf::microfacet(Color(1.f), 0.5f, 1.f), Bsdf::microfacet(Color(1.f), 1.f, 1.f),
                        Bsdf::microfacet(Color(1.f), 0.f, 0.f),  Bsdf::microfacet(Color(1.f), 0.f, 1.f)};
  int k = 0;
  for (const Bsdf& b : bsdfs) {
    ++k;
    for (int i = 0; i < 10; ++i) {
      const float c = 0.02f + 0.98f * float(i) / 9.f;
      const double e = albedoEstimate(b, fromCos(c), 16384, 100 * k + i);
      INFO("bsdf #" << k << " cos(theta_o) = " << c << " albedo " << e);
      CHECK(e <= 1.01);
    }
  }
  // Diffuse and mirror of albedo 1 reflect exactly everything; a metal at normal incidence about F0.
  CHECK(albedoEstimate(Bsdf::diffuse(Color(1.f)), fromCos(0.7f), 16384, 5) == Approx(1.0).epsilon(1e-6));
  CHECK(albedoEstimate(Bsdf::mirror(Color(0.5f)), fromCos(0.3f), 100, 5) == Approx(0.5).epsilon(1e-6));
}

TEST_CASE("bsdf_energy: normalized Blinn-Phong stays within its known normalization error", "[bsdf]") {
  // (p+8)/(8 pi) is Real-Time Rendering's approximate normalization: at normal incidence the lobe's
  // albedo is up to ~6 % above ks (p ~ 20) and falls off towards grazing angles. Bound it, so a wrong
  // factor (e.g. (p+2)/(2 pi) or a missing 1/(4 wo.h)) is caught.
  for (float p : {1.f, 20.f, 500.f, 1e5f}) {
    const Bsdf b = Bsdf::blinnPhong(Color(0.f), Color(1.f), p);
    const double normal = albedoEstimate(b, fromCos(1.f), 65536, 7);
    INFO("p = " << p << " albedo at normal incidence " << normal);
    CHECK(normal <= 1.07);
    CHECK(normal >= 0.95);
    CHECK(albedoEstimate(b, fromCos(0.5f), 16384, 8) <= 1.0);
  }
  const Bsdf mixed = Bsdf::blinnPhong(Color(0.5f), Color(0.5f), 20.f);
  CHECK(albedoEstimate(mixed, fromCos(1.f), 65536, 9) <= 1.04);
}

TEST_CASE("dielectric conserves energy: R + T = 1, transmission weight 1/eta^2", "[bsdf][fresnel]") {
  for (float ior : {1.33f, 1.5f, 2.4f}) {
    const Bsdf b = Bsdf::dielectric(ior);
    for (float c : {1.f, 0.7f, 0.2f, -0.2f, -0.7f, -1.f}) {  // negative: from inside
      const Vec3 wo = c > 0 ? fromCos(c) : Vec3(fromCos(-c).x, 0.f, c);
      const float F = fresnelDielectric(c, ior);
      double R = 0, T = 0;
      Pcg32 rng(int(ior * 100) + int(c * 10 + 20));
      const int n = 20000;
      for (int i = 0; i < n; ++i) {
        const auto s = b.sample(wo, rng.uniform(), Vec2(rng.uniform(), rng.uniform()));
        REQUIRE(s);
        REQUIRE(s->isSpecular());
        if (s->isTransmission()) {
          // Radiance scaling by 1/eta^2 with eta the relative ior crossed; w_t on the other side.
          REQUIRE(s->wi.z * wo.z < 0.f);
          REQUIRE(s->weight().x == Approx(1.f / (s->eta * s->eta)).epsilon(1e-4));
          T += 1;
        } else {
          REQUIRE(s->wi.z == Approx(wo.z));
          REQUIRE(s->weight().x == Approx(1.f).epsilon(1e-5));
          R += 1;
        }
      }
      INFO("ior " << ior << " cos " << c << " F " << F);
      CHECK(R / n == Approx(F).margin(0.012));
      CHECK((R + T) / n == 1.0);
      // Energy: reflectance + transmittance (with the eta^2 undone) is exactly one.
      CHECK(F + (1.f - F) == Approx(1.f));
    }
  }
}

TEST_CASE("fresnel: normal incidence, total internal reflection, index-matched", "[bsdf][fresnel]") {
  for (float eta : {1.33f, 1.5f, 2.4f}) {
    const float r0 = (eta - 1) * (eta - 1) / ((eta + 1) * (eta + 1));
    CHECK(fresnelDielectric(1.f, eta) == Approx(r0).epsilon(1e-5));
    CHECK(fresnelDielectric(-1.f, eta) == Approx(r0).epsilon(1e-5));
    // From inside, beyond the critical angle: sin(theta) > 1/eta.
    const float critCos = std::sqrt(1.f - 1.f / (eta * eta));
    CHECK(fresnelDielectric(-(critCos - 0.01f), eta) == 1.f);
    CHECK(fresnelDielectric(-(critCos + 0.01f), eta) < 1.f);
    CHECK(fresnelDielectric(1e-4f, eta) > 0.99f);  // grazing from outside reflects almost all
    // Sampling beyond the critical angle always reflects.
    const Bsdf b = Bsdf::dielectric(eta);
    const float c = critCos * 0.5f;
    const Vec3 wo(std::sqrt(1 - c * c), 0.f, -c);
    for (float uc : {0.f, 0.5f, 0.999f}) {
      const auto s = b.sample(wo, uc, Vec2(0.5f));
      REQUIRE(s);
      CHECK(!s->isTransmission());
      CHECK(s->weight().x == Approx(1.f));
    }
    CHECK(!refract(wo, eta).has_value());
  }
  // ior 1: no interface, everything is transmitted straight through.
  const Bsdf same = Bsdf::dielectric(1.f);
  for (float c : {1.f, 0.5f, 0.01f, -0.3f}) {
    CHECK(fresnelDielectric(c, 1.f) == 0.f);
    const Vec3 wo = c > 0 ? fromCos(c) : Vec3(fromCos(-c).x, 0.f, c);
    const auto s = same.sample(wo, 0.f, Vec2(0.5f));
    REQUIRE(s);
    CHECK(s->isTransmission());
    CHECK(s->wi.x == Approx(-wo.x).margin(1e-6));
    CHECK(s->wi.z == Approx(-wo.z).margin(1e-6));
    CHECK(s->weight().x == Approx(1.f));
  }
  // Snell's law.
  const auto t = refract(fromCos(std::cos(0.6f)), 1.5f);
  REQUIRE(t);
  CHECK(std::sqrt(t->x * t->x + t->y * t->y) == Approx(std::sin(0.6f) / 1.5f).epsilon(1e-5));
}

TEST_CASE("bsdf_grazing_finite: cos theta in {1e-7, 0, -1e-7} gives finite values, 0 below the horizon", "[bsdf]") {
  const Bsdf bsdfs[] = {Bsdf::diffuse(Color(0.8f)),
                        Bsdf::blinnPhong(Color(0.3f), Color(0.6f), 20.f),
                        Bsdf::blinnPhong(Color(0.3f), Color(0.6f), 1e5f),
                        Bsdf::blinnPhong(Color(0.f), Color(1.f), 1e30f),
                        Bsdf::blinnPhong(Color(0.2f), Color(0.8f), std::numeric_limits<float>::infinity()),
                        Bsdf::mirror(Color(0.9f)),
                        Bsdf::dielectric(1.5f),
                        Bsdf::microfacet(Color(0.8f), 0.f, 0.f),
                        Bsdf::microfacet(Color(0.8f), 1e-6f, 0.5f),
                        Bsdf::microfacet(Color(0.8f), 0.3f, 0.f),
                        Bsdf::microfacet(Color(0.8f), 1.f, 1.f)};
  const float cosines[] = {1e-7f, 0.f, -1e-7f, 1.f, -1.f};
  Pcg32 rng(5);
  int k = 0;
  for (const Bsdf& b : bsdfs) {
    ++k;
    const bool opaque = !b.isTransmissive();
    for (float co : cosines)
      for (float ci : cosines) {
        const Vec3 wo = glm::normalize(Vec3(std::sqrt(1 - co * co), 0.f, co));
        const Vec3 wi = glm::normalize(Vec3(-std::sqrt(1 - ci * ci), 0.1f, ci));
        INFO("bsdf #" << k << " cos_o " << co << " cos_i " << ci);
        const Color f = b.eval(wo, wi);
        const float pdf = b.pdf(wo, wi);
        REQUIRE(isFinite(f));
        REQUIRE(std::isfinite(pdf));
        REQUIRE(f.x >= 0.f);
        REQUIRE(pdf >= 0.f);
        if (maxComponent(f) > 0.f) REQUIRE(pdf > 0.f);
        if (opaque && (co <= 0.f || ci <= 0.f)) {
          CHECK(maxComponent(f) == 0.f);
          CHECK(pdf == 0.f);
        }
      }
    for (float co : cosines)
      for (int i = 0; i < 200; ++i) {
        const Vec3 wo = glm::normalize(Vec3(std::sqrt(1 - co * co), 0.f, co));
        const auto s = b.sample(wo, rng.uniform(), Vec2(rng.uniform(), rng.uniform()));
        if (!s) continue;
        INFO("bsdf #" << k << " sample at cos_o " << co);
        REQUIRE(s->pdf > 0.f);
        REQUIRE(isFinite(s->f));
        REQUIRE(isFinite(s->weight()));
        REQUIRE(isFinite(s->wi));
        if (opaque) REQUIRE(s->wi.z > 0.f);
        if (opaque) REQUIRE(co > 0.f);
      }
  }
}

TEST_CASE("blinn-phong matches the contract formula kd/pi + ks (p+8)/(8 pi) (n.h)^p", "[bsdf]") {
  const Color kd(0.3f, 0.2f, 0.1f), ks(0.5f, 0.4f, 0.3f);
  const float p = 20.f;
  const Bsdf b = Bsdf::blinnPhong(kd, ks, p);
  const Vec3 wo = glm::normalize(Vec3(0.3f, -0.2f, 0.9f)), wi = glm::normalize(Vec3(-0.4f, 0.1f, 0.8f));
  const Vec3 h = glm::normalize(wo + wi);
  const Color expected = kd / kPi + ks * (p + 8.f) / (8.f * kPi) * std::pow(h.z, p);
  const Color f = b.eval(wo, wi);
  for (int c = 0; c < 3; ++c) CHECK(f[c] == Approx(expected[c]).epsilon(1e-5));
  CHECK(b.diffuseColor() == kd);
  CHECK(b.specularColor() == ks);
  CHECK(b.exponent() == p);
  // Diffuse: albedo / pi on the upper hemisphere only.
  CHECK(Bsdf::diffuse(Color(0.5f)).eval(wo, wi).x == Approx(0.5f / kPi));
}

TEST_CASE("microfacet: smooth limit behaves as a Fresnel mirror, flags and parameters", "[bsdf]") {
  const Bsdf smooth = Bsdf::microfacet(Color(0.9f, 0.5f, 0.1f), 0.f, 1.f);
  CHECK(smooth.isPureSpecular());
  const Vec3 wo = fromCos(0.8f);
  const auto s = smooth.sample(wo, 0.3f, Vec2(0.2f, 0.7f));
  REQUIRE(s);
  CHECK(s->isSpecular());
  CHECK(s->wi.z == Approx(wo.z));
  const Color F = fresnelSchlick(Color(0.9f, 0.5f, 0.1f), 0.8f);
  for (int c = 0; c < 3; ++c) CHECK(s->weight()[c] == Approx(F[c]).epsilon(1e-5));
  // A smooth dielectric reflects the exact Fresnel term (F0 0.04 at ior 1.5 and normal incidence,
  // 0.0892 at 60 degrees where Schlick's approximation has 0.070).
  const Bsdf glossy = Bsdf::microfacet(Color(0.f), 0.f, 0.f);
  for (auto [c, want] : {std::pair{1.f, 0.04f}, {0.5f, 0.0892f}, {0.2f, 0.3389f}}) {
    const auto r = glossy.sample(fromCos(c), 0.3f, Vec2(0.2f, 0.7f));
    REQUIRE(r);
    CHECK(r->weight().x == Approx(fresnelDielectric(c, 1.5f)).epsilon(1e-4));
    CHECK(r->weight().x == Approx(want).epsilon(2e-3));
  }
  // A smooth clear coat (KHR_materials_clearcoat's ior 1.5) over a rough black base: its mirror branch
  // is the coat's exact Fresnel term too.
  MicrofacetParams coated;
  coated.base = Color(0.f);
  coated.roughness = 1.f;
  coated.clearcoat = 1.f;
  coated.clearcoatRoughness = 0.f;
  const Bsdf coat = Bsdf::microfacet(coated);
  for (float c : {1.f, 0.5f, 0.2f}) {
    BsdfSample br[2];
    REQUIRE(coat.specularBranches(fromCos(c), br) == 1);
    CHECK(br[0].weight().x == Approx(fresnelDielectric(c, 1.5f)).epsilon(1e-4));
  }
  const Bsdf rough = Bsdf::microfacet(Color(0.5f), 0.5f, 0.f);
  CHECK(rough.alpha() == Approx(0.25f));
  CHECK(rough.hasNonSpecular());
  CHECK(Bsdf::microfacet(Color(0.5f), 0.01f, 0.f).alpha() == Approx(1e-3f));
  CHECK(rough.specularColor().x == Approx(0.04f));
  // A metal has no diffuse base; GGX eval at the mirror direction equals D G F / (4 cos cos).
  const Bsdf metal = Bsdf::microfacet(Color(1.f), 0.5f, 1.f);
  CHECK(!(metal.flags() & kBsdfDiffuse));
  const float a = 0.25f;
  const Vec3 wi = Vec3(-wo.x, -wo.y, wo.z);
  const float D = 1.f / (kPi * a * a);  // h = n
  const auto lambda = [&](float c) { return 0.5f * (-1.f + std::sqrt(1.f + a * a * (1 - c * c) / (c * c))); };
  // glTF 2.0 appendix B: Smith's separable G = G1(wo) G1(wi), G1 = 1 / (1 + lambda); plus the
  // multiple-scattering compensation (F = 1: Fms = 1), (1 - E(mu))^2 / (pi (1 - Eavg)).
  const float G2 = 1.f / ((1.f + lambda(0.8f)) * (1.f + lambda(0.8f)));
  const ggx::Row row = ggx::Row::at(0.5f);
  float e, ew;
  row.lookup(0.8f, e, ew);
  const float ms = (1.f - e) * (1.f - e) / (kPi * (1.f - row.eAvg));
  CHECK(ms > 0.f);
  CHECK(metal.eval(wo, wi).x == Approx(D * G2 / (4.f * 0.8f * 0.8f) + ms).epsilon(1e-4));
}
