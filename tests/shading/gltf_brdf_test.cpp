// The microfacet material is the glTF 2.0 metallic-roughness BRDF (spec appendix B) made energy-conserving:
// checked against the spec's formulas and the documented energy terms written out here, and in a furnace
// over a metallic x roughness sweep.
#include <catch2/catch.hpp>

#include <cmath>

#include "renderer/core/Rng.h"
#include "renderer/shading/Bsdf.h"
#include "renderer/shading/GgxTables.h"
#include "tests/shading/ExactFresnel.h"

using namespace lucent;

namespace {

constexpr double kPiD = 3.14159265358979323846;

Vec3 dir(float cosTheta, float phi) {
  const float s = std::sqrt(std::max(0.f, 1.f - cosTheta * cosTheta));
  return {s * std::cos(phi), s * std::sin(phi), cosTheta};
}

using test::fresnelExact;  // tests/shading/ExactFresnel.h
using test::fresnelShape;

// glTF 2.0 appendix B's single-scattering terms as the spec writes them (N = +z, V = wo, L = wi), in
// double, with the dielectric's fresnel_mix following the exact Fresnel curve at ior 1.5 (0.04 + 0.96
// shape(V.H), where the spec writes Schlick's (1 - V.H)^5 as its approximation; the metal keeps
// Schlick's), plus the energy terms of issue 28 as docs/scene-format.md states them: Kulla-Conty's
// compensation Fms (1 - E(V)) (1 - E(L)) / (pi (1 - Eavg)) with Fms = Favg^2 Eavg / (1 - Favg (1 - Eavg)),
// and the diffuse base by albedo scaling kd/pi (1 - Es(V)) (1 - Es(L)) / (1 - Es_avg), where the spec has
// fresnel_mix's 1 - F(V.H) (which gains energy at grazing angles). E, Ew, Ed from the tables; the
// shape's average by quadrature here.
DVec3 specBrdf(const DVec3& base, double metallic, double roughness, const DVec3& V, const DVec3& L,
               bool energyTerms = true) {
  const double a = std::max(roughness * roughness, 1e-3), a2 = a * a;
  const DVec3 H = glm::normalize(V + L);
  const double NdotH = H.z, NdotL = L.z, NdotV = V.z, VdotH = glm::dot(V, H), LdotH = glm::dot(L, H);
  const auto chi = [](double x) { return x > 0 ? 1.0 : 0.0; };
  const double D = a2 * chi(NdotH) / (kPiD * std::pow(NdotH * NdotH * (a2 - 1) + 1, 2));
  const double Vis = chi(LdotH) * chi(VdotH) /
                     ((std::abs(NdotL) + std::sqrt(a2 + (1 - a2) * NdotL * NdotL)) *
                      (std::abs(NdotV) + std::sqrt(a2 + (1 - a2) * NdotV * NdotV)));
  const double specular = Vis * D;
  const double w = std::pow(1 - std::abs(VdotH), 5);
  const DVec3 metal = (base + (DVec3(1) - base) * w) * specular;  // conductor_fresnel(f0 = base)
  const double fr = 0.04 + 0.96 * fresnelShape(std::abs(VdotH), 1.5);  // fresnel_mix(ior = 1.5)
  if (!energyTerms) return (1 - metallic) * fr * specular + metallic * metal;
  const ggx::Row row = ggx::Row::at(float(roughness));
  const ggx::DielectricRow drow = ggx::DielectricRow::at(row, 1.5f);
  float eV, ewV, eL, ewL;
  row.lookup(float(NdotV), eV, ewV);
  row.lookup(float(NdotL), eL, ewL);
  const double edV = drow.lookup(float(NdotV)), edL = drow.lookup(float(NdotL));
  const double eAvg = row.eAvg, edAvg = drow.avg;
  double shapeAvg = 0;
  for (int i = 0; i < 4096; ++i) shapeAvg += 2 * fresnelShape((i + 0.5) / 4096, 1.5) * (i + 0.5) / 4096 / 4096;
  const auto kc = [&](double f0, double wAvg) {
    const double fAvg = f0 + (1 - f0) * wAvg;
    return fAvg * fAvg * eAvg / (1 - fAvg * (1 - eAvg));
  };
  const DVec3 fmsMetal(kc(base.x, 1.0 / 21), kc(base.y, 1.0 / 21), kc(base.z, 1.0 / 21));
  const double fmsD = kc(0.04, shapeAvg);
  const double msShape = (1 - eV) * (1 - eL) / (kPiD * (1 - eAvg));
  const auto es = [&](double e, double ed) { return 0.04 * e + 0.96 * ed + fmsD * (1 - e); };
  const double esAvg = 0.04 * eAvg + 0.96 * edAvg + fmsD * (1 - eAvg);
  const DVec3 diffuse = base / kPiD * ((1 - es(eV, edV)) * (1 - es(eL, edL)) / (1 - esAvg));
  const DVec3 dielectric = diffuse + fr * specular + fmsD * msShape;
  return (1 - metallic) * dielectric + metallic * (metal + fmsMetal * msShape);
}

// E[f cos / pdf] over BSDF samples: the directional albedo, with its standard error.
void albedo(const Bsdf& b, const Vec3& wo, int n, std::uint64_t seed, double& mean, double& stderr_) {
  Pcg32 rng(seed);
  double s = 0, s2 = 0;
  for (int i = 0; i < n; ++i) {
    const auto smp = b.sample(wo, rng.uniform(), Vec2(rng.uniform(), rng.uniform()));
    const double w = smp ? double(maxComponent(smp->weight())) : 0.0;
    s += w, s2 += w * w;
  }
  mean = s / n;
  stderr_ = std::sqrt(std::max(0.0, s2 / n - mean * mean) / n);
}

// GGX's single-scattering directional albedo with F = 1 (what a white metal reflects without
// multiple scattering), by midpoint quadrature of the spec's D V cos over the hemisphere.
double ggxSingleScattering(double roughness, const DVec3& V) {
  const int N = 1024;
  double sum = 0;
  for (int i = 0; i < N; ++i)
    for (int j = 0; j < N; ++j) {
      const double mu = (i + 0.5) / N, phi = 2 * kPiD * (j + 0.5) / N, s = std::sqrt(1 - mu * mu);
      const DVec3 L(s * std::cos(phi), s * std::sin(phi), mu);
      sum += specBrdf(DVec3(1), 1.0, roughness, V, L, false).x * mu;
    }
  return sum * 2 * kPiD / (double(N) * N);
}

}  // namespace

TEST_CASE("gltf brdf: eval equals the spec's appendix B terms plus the energy terms", "[bsdf][gltf]") {
  const Color base(0.9f, 0.5f, 0.2f);
  for (float metallic : {0.f, 0.3f, 1.f})
    for (float roughness : {0.2f, 0.5f, 1.f})
      for (auto [co, ci, phi] : {std::tuple{1.f, 0.7f, 0.f}, {0.8f, 0.8f, 3.14159f}, {0.3f, 0.9f, 2.f},
                                 {0.05f, 0.6f, 1.f}, {0.6f, 0.1f, 3.f}}) {
        const Vec3 wo = dir(co, 0.f), wi = dir(ci, phi);
        const Bsdf b = Bsdf::microfacet(base, roughness, metallic);
        const Color f = b.eval(wo, wi);
        const DVec3 want = specBrdf(DVec3(base), metallic, roughness, DVec3(wo), DVec3(wi));
        INFO("metallic " << metallic << " roughness " << roughness << " cos_o " << co << " cos_i " << ci);
        for (int k = 0; k < 3; ++k) CHECK(f[k] == Approx(want[k]).epsilon(5e-4).margin(1e-6));
      }
}

TEST_CASE("gltf brdf: furnace over metallic x roughness, no gain - white metal loses only GGX's single-scattering loss",
          "[bsdf][gltf][furnace]") {
  for (float metallic : {0.f, 0.25f, 0.5f, 0.75f, 1.f})
    for (float roughness : {0.f, 0.1f, 0.3f, 0.6f, 1.f})
      for (float c : {1.f, 0.6f, 0.2f, 0.03f}) {
        double mean, se;
        albedo(Bsdf::microfacet(Color(1.f), roughness, metallic), dir(c, 0.f), 20000,
               std::uint64_t(metallic * 100 + roughness * 10 + c * 1000), mean, se);
        INFO("metallic " << metallic << " roughness " << roughness << " cos_o " << c << ": albedo " << mean << " +- " << se);
        CHECK(mean <= 1.0 + 4 * se + 1e-6);
      }
  // A white metal reflects everything: GGX's single scattering (which loses 5 % at alpha = 1, normal
  // incidence, and more at grazing angles) plus the compensation lobe, which restores exactly the rest.
  for (float roughness : {0.5f, 1.f})
    for (float c : {1.f, 0.5f, 0.1f}) {
      const Vec3 wo = dir(c, 0.f);
      double mean, se;
      albedo(Bsdf::microfacet(Color(1.f), roughness, 1.f), wo, 200000, 77, mean, se);
      const double ess = ggxSingleScattering(roughness, DVec3(wo));
      INFO("roughness " << roughness << " cos_o " << c << ": albedo " << mean << " +- " << se << ", E_ss " << ess);
      CHECK(std::abs(mean - 1.0) < 4 * se + 6e-3);
      if (roughness == 1.f && c == 1.f) CHECK(ess < 0.97);  // the known ~5 % loss at alpha = 1
    }
}

TEST_CASE("gltf brdf: sampling weights agree with eval / pdf, and pdf integrates to the returned fraction", "[bsdf][gltf]") {
  Pcg32 rng(5);
  for (float metallic : {0.f, 0.5f, 1.f})
    for (float roughness : {0.3f, 0.8f}) {
      const Bsdf b = Bsdf::microfacet(Color(0.7f, 0.4f, 0.9f), roughness, metallic);
      const Vec3 wo = dir(0.7f, 0.f);
      const int n = 200000;
      int returned = 0;
      for (int i = 0; i < n; ++i) {
        const auto s = b.sample(wo, rng.uniform(), Vec2(rng.uniform(), rng.uniform()));
        if (!s) continue;
        ++returned;
        float pdf = 0.f;
        const Color f = b.evalPdf(wo, s->wi, pdf);
        REQUIRE(pdf == Approx(s->pdf).epsilon(1e-4));
        for (int k = 0; k < 3; ++k) REQUIRE(f[k] == Approx(s->f[k]).epsilon(1e-4));
      }
      // Integral of the pdf over the hemisphere (quadrature): 1 minus what VNDF sampling sends below.
      const int N = 512;
      double total = 0;
      for (int i = 0; i < N; ++i)
        for (int j = 0; j < N; ++j) {
          const float mu = (i + 0.5f) / N, phi = 2 * kPi * (j + 0.5f) / N;
          total += b.pdf(wo, dir(mu, phi));
        }
      total *= 2 * kPi / (double(N) * N);
      // Visible-normal samples that reflect below the horizon are dropped (sample() returns nothing): the
      // pdf integrates over the upper hemisphere to exactly the fraction of samples returned.
      const double fraction = double(returned) / n;
      INFO("metallic " << metallic << " roughness " << roughness << ": integral of pdf " << total << ", returned "
                       << fraction);
      CHECK(total <= 1.0 + 2e-3);
      CHECK(total == Approx(fraction).margin(5e-3));
    }
}
