// The microfacet material keeps its energy (issue 28): white furnaces of every lobe by sampling, the
// albedo tables against an independent quadrature, the analytic albedo (Bsdf::albedo) against the
// sampled one for coloured materials, and reciprocity.
#include <catch2/catch.hpp>

#include <cmath>

#include "renderer/core/Rng.h"
#include "renderer/shading/Bsdf.h"
#include "renderer/shading/GgxTables.h"
#include "tests/shading/ExactFresnel.h"

using namespace lucent;

namespace {

Vec3 dir(float cosTheta, float phi = 0.f) {
  const float s = std::sqrt(std::max(0.f, 1.f - cosTheta * cosTheta));
  return {s * std::cos(phi), s * std::sin(phi), cosTheta};
}

// E[f |cos| / pdf] over BSDF samples per channel, transmission's 1/eta^2 undone (energy, not radiance).
DVec3 sampledAlbedo(const Bsdf& b, const Vec3& wo, int n, std::uint64_t seed, double* stderrMax = nullptr) {
  Pcg32 rng(seed);
  DVec3 s(0.0), s2(0.0);
  for (int i = 0; i < n; ++i) {
    const auto smp = b.sample(wo, rng.uniform(), Vec2(rng.uniform(), rng.uniform()));
    if (!smp) continue;
    DVec3 w(smp->weight());
    if (smp->isTransmission()) w *= double(smp->eta) * smp->eta;
    s += w, s2 += w * w;
  }
  const DVec3 mean = s / double(n);
  if (stderrMax) {
    const DVec3 var = s2 / double(n) - mean * mean;
    *stderrMax = std::sqrt(std::max(0.0, std::max(var.x, std::max(var.y, var.z))) / n);
  }
  return mean;
}

constexpr double kPiD = 3.14159265358979323846;

using test::fresnelExact;  // tests/shading/ExactFresnel.h
using test::fresnelShape;
constexpr double kEtas[3] = {1.2, 1.5, 2.2};

// GGX single scattering with F = 1, with Schlick's weight and with the dielectric's Fresnel shape at
// kEtas, by midpoint quadrature over wi in (mu, phi): D V cos, written out here from the glTF spec
// (separable Smith).
void quadratureAlbedo(double roughness, double muO, double& e, double& ew, double* ed = nullptr) {
  const double a = std::max(roughness * roughness, 1e-3), a2 = a * a;
  const DVec3 V(std::sqrt(1 - muO * muO), 0, muO);
  const int N = 1500;
  e = ew = 0;
  if (ed) ed[0] = ed[1] = ed[2] = 0;
  const double f0[3] = {fresnelExact(1, kEtas[0]), fresnelExact(1, kEtas[1]), fresnelExact(1, kEtas[2])};
  for (int i = 0; i < N; ++i)
    for (int j = 0; j < N / 2; ++j) {  // phi in [0, pi], doubled by symmetry
      const double x = (i + 0.5) / N, mu = x * x, phi = kPiD * (j + 0.5) / (N / 2), s = std::sqrt(1 - mu * mu);
      const DVec3 L(s * std::cos(phi), s * std::sin(phi), mu);
      const DVec3 H = glm::normalize(V + L);
      const double D = a2 / (kPiD * std::pow(H.z * H.z * (a2 - 1) + 1, 2));
      const double Vis = 1.0 / ((mu + std::sqrt(a2 + (1 - a2) * mu * mu)) * (muO + std::sqrt(a2 + (1 - a2) * muO * muO)));
      const double w = D * Vis * mu * 2 * x;  // dmu = 2 x dx
      e += w;
      ew += w * std::pow(1 - glm::dot(V, H), 5);
      if (ed)
        for (int k = 0; k < 3; ++k) ed[k] += w * fresnelShape(glm::dot(V, H), kEtas[k], f0[k]);
    }
  const double cell = (1.0 / N) * (kPiD / (N / 2)) * 2;
  e *= cell, ew *= cell;
  if (ed)
    for (int k = 0; k < 3; ++k) ed[k] *= cell;
}

}  // namespace

TEST_CASE("ggx tables: E / Ew / Ed agree with an independent quadrature of the spec's formulas", "[bsdf][energy]") {
  for (double r : {0.15, 0.3, 0.5, 0.8, 1.0})
    for (double mu : {0.95, 0.6, 0.3, 0.12}) {
      // Ed at every other roughness (the quadrature's Fresnel terms cost as much as the rest).
      const bool withEd = r == 0.15 || r == 0.5 || r == 1.0;
      double e, ew, ed[3];
      quadratureAlbedo(r, mu, e, ew, withEd ? ed : nullptr);
      const ggx::Row row = ggx::Row::at(float(r));
      float te, tew;
      row.lookup(float(mu), te, tew);
      INFO("roughness " << r << " mu " << mu << ": table " << te << " / " << tew << ", quadrature " << e << " / " << ew);
      CHECK(std::abs(te - e) < 3e-3);
      CHECK(std::abs(tew - ew) < 2e-3);
      for (int k = 0; k < 3 && withEd; ++k) {
        const float ted = ggx::DielectricRow::at(row, float(kEtas[k])).lookup(float(mu));
        INFO("eta " << kEtas[k] << ": Ed table " << ted << ", quadrature " << ed[k]);
        CHECK(std::abs(ted - ed[k]) < 3e-3);  // as E: the interpolation near grazing at low roughness
      }
    }
  // The smooth shape's cosine average (Kulla-Conty's Favg of the dielectric) against a midpoint rule.
  for (double eta : kEtas) {
    double avg = 0;
    for (int i = 0; i < 20000; ++i) avg += 2 * fresnelShape((i + 0.5) / 20000, eta) * (i + 0.5) / 20000 / 20000;
    CHECK(ggx::DielectricRow::at(ggx::Row::at(0.5f), float(eta)).shapeAvg == Approx(avg).margin(1e-3));
  }
}

TEST_CASE("white furnace: a white dielectric or metal reflects everything at every angle and roughness",
          "[bsdf][energy][furnace]") {
  for (float metallic : {0.f, 1.f})
    for (float r : {0.f, 0.05f, 0.3f, 0.6f, 1.f})
      for (float mu : {1.f, 0.7f, 0.4f, 0.2f, 0.1f, 0.04f}) {
        const Bsdf b = Bsdf::microfacet(Color(1.f), r, metallic);
        double se;
        const DVec3 a = sampledAlbedo(b, dir(mu), 40000, std::uint64_t(1000 * r + 10 * mu + metallic), &se);
        const Color table = b.albedo(dir(mu));
        INFO("metallic " << metallic << " roughness " << r << " mu " << mu << ": sampled " << a.x << " +- " << se
                         << ", tables " << table.x);
        CHECK(a.x == Approx(1.0).margin(0.012 + 4 * se));
        CHECK(table.x == Approx(1.0).margin(2e-3));
      }
}

TEST_CASE("coloured furnace: sampled albedo equals the tables' analytic albedo", "[bsdf][energy][furnace]") {
  struct Case {
    const char* name;
    MicrofacetParams p;
  };
  std::vector<Case> cases;
  for (float r : {0.05f, 0.3f, 0.6f, 1.f}) {
    MicrofacetParams p;
    p.base = Color(0.5f);
    p.roughness = r;
    cases.push_back({"dielectric 0.5", p});
    p.metallic = 1.f;
    cases.push_back({"metal 0.5", p});
    p.base = Color(1.f, 0.78f, 0.34f);
    cases.push_back({"gold", p});
    p.metallic = 0.4f;
    p.base = Color(0.9f, 0.2f, 0.1f);
    p.specularColor = Color(0.5f, 1.f, 2.f);
    p.specular = 0.7f;
    p.ior = 1.8f;
    cases.push_back({"blend, specular colour", p});
    p.metallic = 0.f;
    p.clearcoat = 0.8f;
    p.clearcoatRoughness = 0.2f;
    cases.push_back({"clear coat", p});
    p.clearcoat = 0.f;
    p.transmission = 0.6f;
    cases.push_back({"transmission", p});
  }
  int k = 0;
  for (const Case& c : cases)
    for (float mu : {0.9f, 0.5f, 0.2f}) {
      const Bsdf b = Bsdf::microfacet(c.p);
      double se;
      const DVec3 a = sampledAlbedo(b, dir(mu), 40000, std::uint64_t(++k), &se);
      const Color t = b.albedo(dir(mu));
      INFO(c.name << " roughness " << c.p.roughness << " mu " << mu << ": sampled " << a.x << " " << a.y << " " << a.z
                  << " +- " << se << ", tables " << t.x << " " << t.y << " " << t.z);
      const double tol = 0.01 * maxComponent(t) + 4 * se;
      for (int ch = 0; ch < 3; ++ch) CHECK(a[ch] == Approx(t[ch]).margin(tol));
    }
}

TEST_CASE("white furnace: clear coat and transmission keep the energy too", "[bsdf][energy][furnace]") {
  for (float r : {0.05f, 0.3f, 0.6f, 1.f})
    for (float cr : {0.f, 0.1f, 0.5f})
      for (float mu : {1.f, 0.5f, 0.15f}) {
        MicrofacetParams p;
        p.base = Color(1.f);
        p.roughness = r;
        p.clearcoat = 1.f;
        p.clearcoatRoughness = cr;
        for (float metallic : {0.f, 1.f}) {
          p.metallic = metallic;
          double se;
          const DVec3 a = sampledAlbedo(Bsdf::microfacet(p), dir(mu), 20000, std::uint64_t(r * 100 + cr * 10 + mu), &se);
          INFO("coated, metallic " << metallic << " roughness " << r << " coat roughness " << cr << " mu " << mu
                                   << ": " << a.x << " +- " << se);
          CHECK(a.x == Approx(1.0).margin(0.02 + 4 * se));
          CHECK(a.x <= 1.01 + 4 * se);
        }
      }
  // Rough glass, from outside and from inside (total internal reflection included).
  for (float r : {0.f, 0.05f, 0.3f, 0.6f, 1.f})
    for (float ior : {1.33f, 1.5f, 2.4f})
      for (float mu : {1.f, 0.6f, 0.25f, -0.3f, -0.8f}) {
        MicrofacetParams p;
        p.base = Color(1.f);
        p.roughness = r;
        p.ior = ior;
        p.transmission = 1.f;
        Vec3 wo = dir(std::abs(mu));
        wo.z = mu;
        double se;
        const DVec3 a = sampledAlbedo(Bsdf::microfacet(p), wo, 20000, std::uint64_t(r * 100 + ior * 10 + mu * 7 + 50), &se);
        INFO("glass roughness " << r << " ior " << ior << " cos_o " << mu << ": " << a.x << " +- " << se);
        CHECK(a.x == Approx(1.0).margin(0.015 + 4 * se));
      }
}

// (The clear coat attenuates the base's GGX reflection by k(mu_o) alone, which is not reciprocal:
// Microfacet.cpp says why.)
// KHR_materials_specular on the glass: its fresnel_mix weights the transmission by 1 - max(F) as it
// does the diffuse base, F = F0 + (F90 - F0) w with F0 scaled by specular and tinted by specular_color,
// F90 = specular. Without it (the glass ignored both before) a glass of specular 0 still reflected 4 %.
TEST_CASE("glass with KHR_materials_specular: the smooth branches follow F, a white glass keeps its largest channel's energy",
          "[bsdf][energy][furnace]") {
  MicrofacetParams p;
  p.base = Color(1.f);
  p.transmission = 1.f;
  p.roughness = 0.f;
  p.specular = 0.5f;
  for (float c : {1.f, 0.5f, 0.2f}) {
    BsdfSample br[2];
    REQUIRE(Bsdf::microfacet(p).specularBranches(dir(c), br) == 2);
    const double F = 0.5 * fresnelShape(c, 1.5) * (1 - 0.04) + 0.5 * 0.04;  // specular x the exact term
    CHECK(br[0].weight().x == Approx(F).epsilon(1e-4));
    CHECK(br[1].weight().x * 1.5 * 1.5 == Approx(1 - F).epsilon(1e-4));
  }
  // By default (specular 1) the parts add up to the exact glass's tabulated albedo.
  for (float ior : {1.33f, 1.5f, 2.4f})
    for (float r : {0.1f, 0.5f, 0.9f})
      for (float mu : {0.95f, 0.5f, 0.1f}) {
        float q[4];
        ggx::glassParts(mu, r, ior, q);
        const float f0 = sqr((ior - 1) / (ior + 1));
        const float e = f0 * q[0] + (1 - f0) * q[1] + (1 - f0) * (q[2] - q[3]);
        INFO("ior " << ior << " roughness " << r << " mu " << mu);
        CHECK(e == Approx(ggx::glassAlbedo(mu, r, ior, false)).margin(1e-3));
      }
  p.specular = 0.f;
  BsdfSample br[2];
  REQUIRE(Bsdf::microfacet(p).specularBranches(dir(0.7f), br) == 1);
  CHECK(br[0].isTransmission());
  CHECK(br[0].weight().x * 1.5 * 1.5 == Approx(1.0).epsilon(1e-5));
  for (float r : {0.f, 0.3f, 0.7f})
    for (float spec : {0.3f, 0.8f})
      for (float mu : {1.f, 0.5f, 0.2f}) {
        p.roughness = r;
        p.specular = spec;
        p.specularColor = Color(1.f, 0.5f, 0.2f);
        p.ior = 1.6f;
        const Bsdf b = Bsdf::microfacet(p);
        double se;
        const DVec3 a = sampledAlbedo(b, dir(mu), 20000, std::uint64_t(r * 100 + spec * 10 + mu * 3 + 7), &se);
        const Color t = b.albedo(dir(mu));
        INFO("roughness " << r << " specular " << spec << " mu " << mu << ": sampled " << a.x << " " << a.y << " "
                          << a.z << " +- " << se << ", tables " << t.x << " " << t.y << " " << t.z);
        CHECK(a.x == Approx(1.0).margin(0.015 + 4 * se));  // the largest channel: F0's red
        CHECK(t.x == Approx(1.0).margin(3e-3));
        for (int ch = 0; ch < 3; ++ch) CHECK(a[ch] == Approx(t[ch]).margin(0.01 + 4 * se));
        CHECK(a.z < a.x);  // the tinted F0 reflects less blue
      }
}

TEST_CASE("microfacet reciprocity: f(wo, wi) = f(wi, wo) for the opaque material", "[bsdf][energy]") {
  Pcg32 rng(17);
  std::vector<MicrofacetParams> ps(4);
  ps[0].base = Color(0.8f, 0.5f, 0.2f), ps[0].roughness = 0.4f;
  ps[1].base = Color(0.9f, 0.6f, 0.3f), ps[1].roughness = 0.7f, ps[1].metallic = 1.f;
  ps[2].base = Color(0.3f, 0.6f, 0.9f), ps[2].roughness = 0.2f, ps[2].metallic = 0.3f;
  ps[3].base = Color(0.6f), ps[3].roughness = 1.f, ps[3].specular = 0.5f, ps[3].ior = 1.4f;
  for (const MicrofacetParams& p : ps) {
    const Bsdf b = Bsdf::microfacet(p);
    for (int i = 0; i < 2000; ++i) {
      const Vec3 wo = dir(0.02f + 0.98f * rng.uniform(), 6.283f * rng.uniform());
      const Vec3 wi = dir(0.02f + 0.98f * rng.uniform(), 6.283f * rng.uniform());
      const Color a = b.eval(wo, wi), c = b.eval(wi, wo);
      for (int k = 0; k < 3; ++k) REQUIRE(a[k] == Approx(c[k]).epsilon(1e-4).margin(1e-7));
    }
  }
}

// Up to 66 degrees from the normal; beyond, the coat's Fresnel reflection (physical, and Cycles' too)
// rises well above a Lambertian's 1/pi in forward directions.
TEST_CASE("white rough dielectric looks like Lambert: within a few percent of 1/pi", "[bsdf][energy]") {
  const Bsdf b = Bsdf::microfacet(Color(1.f), 1.f, 0.f);
  double worst = 0;
  for (float co : {0.95f, 0.7f, 0.4f})
    for (float ci : {0.95f, 0.7f, 0.4f})
      for (float phi : {0.f, 1.5f, 3.1f}) {
        const double f = b.eval(dir(co), dir(ci, phi)).x * kPiD;
        worst = std::max(worst, std::abs(f - 1.0));
      }
  INFO("worst |pi f - 1| of a white dielectric of roughness 1: " << worst);
  CHECK(worst < 0.06);
}
