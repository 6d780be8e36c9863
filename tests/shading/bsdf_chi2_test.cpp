#include <catch2/catch.hpp>

#include "renderer/core/Rng.h"
#include "renderer/shading/Bsdf.h"
#include "tests/shading/Chi2.h"

using namespace lucent;

namespace {

struct Case {
  std::string name;
  Bsdf bsdf;
};

template <class F>
Bsdf microfacet(Color base, float roughness, float metallic, F&& set) {
  MicrofacetParams p;
  p.base = base, p.roughness = roughness, p.metallic = metallic;
  set(p);
  return Bsdf::microfacet(p);
}

std::vector<Case> cases() {
  const Color base(0.8f, 0.6f, 0.4f);
  return {
      {"diffuse", Bsdf::diffuse(Color(0.8f))},
      {"phong p=1 kd=.5 ks=.5", Bsdf::blinnPhong(Color(0.5f), Color(0.5f), 1.f)},
      {"phong p=20 kd=.2 ks=.7", Bsdf::blinnPhong(Color(0.2f), Color(0.7f, 0.6f, 0.5f), 20.f)},
      {"phong p=500 kd=.1 ks=.9", Bsdf::blinnPhong(Color(0.1f), Color(0.9f), 500.f)},
      {"phong p=20 ks only", Bsdf::blinnPhong(Color(0.f), Color(1.f), 20.f)},
      {"ggx r=0.1 m=0", Bsdf::microfacet(base, 0.1f, 0.f)},
      {"ggx r=0.1 m=1", Bsdf::microfacet(base, 0.1f, 1.f)},
      {"ggx r=0.5 m=0", Bsdf::microfacet(base, 0.5f, 0.f)},
      {"ggx r=0.5 m=1", Bsdf::microfacet(base, 0.5f, 1.f)},
      {"ggx r=1.0 m=0", Bsdf::microfacet(base, 1.0f, 0.f)},
      {"ggx r=1.0 m=1", Bsdf::microfacet(base, 1.0f, 1.f)},
      // glTF metallic-roughness blends: both lobes at once, with the F(V.H)-weighted base.
      {"ggx r=0.3 m=0.5", Bsdf::microfacet(base, 0.3f, 0.5f)},
      {"ggx r=0.7 m=0.2", Bsdf::microfacet(Color(0.95f, 0.2f, 0.6f), 0.7f, 0.2f)},
      // Issue 28's lobes: the clear coat over a rough base, KHR_materials_specular, rough glass (its
      // transmission below the horizon is binned like the rest of the sphere).
      {"ggx r=0.5 coat r=0.15", microfacet(base, 0.5f, 0.f, [](MicrofacetParams& p) {
         p.clearcoat = 1.f;
         p.clearcoatRoughness = 0.15f;
       })},
      {"ggx r=0.4 specular colour ior 1.8", microfacet(base, 0.4f, 0.f, [](MicrofacetParams& p) {
         p.specular = 0.6f;
         p.specularColor = Color(2.f, 1.f, 0.5f);
         p.ior = 1.8f;
       })},
      {"glass r=0.3 ior 1.5", microfacet(Color(1.f), 0.3f, 0.f, [](MicrofacetParams& p) { p.transmission = 1.f; })},
      {"transmission 0.5 r=0.6 m=0.2", microfacet(base, 0.6f, 0.2f, [](MicrofacetParams& p) {
         p.transmission = 0.5f;
         p.ior = 1.33f;
       })},
  };
}

// Glass seen from inside (wo below the surface): total internal reflection and refraction out.
std::vector<Case> insideCases() {
  return {{"glass r=0.3 ior 1.5, inside", microfacet(Color(1.f), 0.3f, 0.f, [](MicrofacetParams& p) { p.transmission = 1.f; })},
          {"glass r=0.7 ior 2.4, inside", microfacet(Color(0.8f), 0.7f, 0.f, [](MicrofacetParams& p) {
             p.transmission = 1.f;
             p.ior = 2.4f;
           })}};
}

const float kIncident[] = {1.f, 0.5f, 0.05f};

}  // namespace

TEST_CASE("bsdf_chi2: sample() follows pdf() for every BSDF and incident angle", "[bsdf][chi2]") {
  auto all = cases();
  const std::size_t outside = all.size();
  for (Case& c : insideCases()) all.push_back(std::move(c));
  const int tests = int(all.size()) * 3;
  const double alpha = test::sidak(0.01, tests);
#if defined(LUCENT_SANITIZE)
  // Under ASan+UBSan (deploy/sanitize.sh) the test is there for memory and UB checks of sample()/pdf():
  // a quarter of the samples keeps every cell's expected count well above the chi-square minimum and
  // the run at 1/4 of its 87 s there.
  const int n = 250'000;
#else
  const int n = 1'000'000;
#endif
  int seed = 0;
  for (std::size_t ci = 0; ci < all.size(); ++ci) {
    const Case& c = all[ci];
    for (float cosI : kIncident) {
      const float z = ci < outside ? cosI : -cosI;
      const Vec3 wo(std::sqrt(1.f - cosI * cosI), 0.f, z);
      Pcg32 rng(1234, ++seed);
      const Bsdf& b = c.bsdf;
      auto sample = [&]() -> std::optional<Vec3> {
        const float uc = rng.uniform();
        const Vec2 u(rng.uniform(), rng.uniform());
        const auto s = b.sample(wo, uc, u);
        if (!s) return std::nullopt;
        return s->wi;
      };
      // Narrow lobes, and the 1/(4 wo.h) Jacobian that varies fast at grazing incidence, need a finer
      // integration of the pdf per cell.
      // (adaptive per cell, up to 512 intervals).
      const int simpson = 8, refine = 512;
      // Issue 28's cases (after the first 13): 400k samples, still > 100 per cell on average, to keep
      // the suite's time.
      const int samples = ci < 13 ? n : std::min(n, 400'000);
      const auto r = test::chi2Test(sample, [&](const Vec3& wi) { return double(b.pdf(wo, wi)); }, samples, alpha, 40,
                                    80, simpson, refine);
      INFO(c.name << " cos(theta_o) = " << z << ": " << r.message);
      CHECK(r.ok);
    }
  }
}

TEST_CASE("bsdf_consistency: sample() agrees with eval() and pdf() - weight = eval*cos/pdf", "[bsdf]") {
  Pcg32 rng(99);
  for (const Case& c : cases()) {
    INFO(c.name);
    int checked = 0;
    for (int i = 0; i < 20000; ++i) {
      const float z = rng.uniform();
      const float phi = 2.f * kPi * rng.uniform();
      const Vec3 wo(std::sqrt(1 - z * z) * std::cos(phi), std::sqrt(1 - z * z) * std::sin(phi), z);
      const auto s = c.bsdf.sample(wo, rng.uniform(), Vec2(rng.uniform(), rng.uniform()));
      if (!s) continue;
      ++checked;
      const Color f = c.bsdf.eval(wo, s->wi);
      const float pdf = c.bsdf.pdf(wo, s->wi);
      REQUIRE(pdf > 0.f);
      REQUIRE(s->pdf == Approx(pdf).epsilon(1e-4));
      for (int k = 0; k < 3; ++k) REQUIRE(s->f[k] == Approx(f[k]).epsilon(1e-4).margin(1e-12));
      const Color w = f * std::abs(s->wi.z) / pdf;
      for (int k = 0; k < 3; ++k) REQUIRE(s->weight()[k] == Approx(w[k]).epsilon(1e-4).margin(1e-12));
      REQUIRE(isFinite(s->weight()));
    }
    CHECK(checked > 10000);
    // Random pairs: the support of eval and pdf is the same (never f > 0 with pdf <= 0).
    for (int i = 0; i < 20000; ++i) {
      const Vec3 wo = glm::normalize(Vec3(rng.uniform() - 0.5f, rng.uniform() - 0.5f, rng.uniform()));
      const Vec3 wi = glm::normalize(Vec3(rng.uniform() - 0.5f, rng.uniform() - 0.5f, rng.uniform() - 0.2f));
      const Color f = c.bsdf.eval(wo, wi);
      const float pdf = c.bsdf.pdf(wo, wi);
      REQUIRE(isFinite(f));
      REQUIRE(std::isfinite(pdf));
      if (maxComponent(f) > 0.f) REQUIRE(pdf > 0.f);
    }
  }
}
