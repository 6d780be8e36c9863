// Furnaces: closed enclosures whose radiance is known in closed form, rendered end to end (JSON ->
// parser -> RenderSession -> render()) with Russian roulette, MIS and area-light NEE all on. These
// complement tests/trace/analytic_test.cpp (a sphere enclosure, roulette off for the depth series) with a
// triangle-mesh enclosure, where the emitter is an area light sampled by NEE and weighted by MIS.
#include <catch2/catch.hpp>

#include <algorithm>
#include <cstdio>

#include <array>

#include "renderer/shading/Bsdf.h"
#include "tests/stability/StabilityHarness.h"

using namespace lucent;
using namespace lucent::stability;

namespace {

// How the box's faces emit: one-sided towards the inside (the winding faces in), one-sided towards the
// outside (nothing reaches the camera inside), or two-sided with the outward winding.
enum class Walls { Inward, Outward, TwoSided };

// Camera at the centre of the closed box [-1,1]^3, every face diffuse rho emitting Le.
std::string boxFurnace(double rho, double Le, int maxDepth, int spp, const char* strategy = "mis", int rrDepth = 3,
                       Walls walls = Walls::Inward) {
  return std::string(R"({"film":{"width":16,"height":16},
    "camera":{"position":[0.1,0.05,0.02],"look_at":[0.3,0.2,-1],"up":[0,1,0],"fov_y":120},
    "render":{"spp":)") + std::to_string(spp) + ",\"max_depth\":" + std::to_string(maxDepth) +
         ",\"rr_depth\":" + std::to_string(rrDepth) + ",\"light_sampling\":\"" + strategy + R"("},
    "materials":{"wall":{"type":"diffuse","albedo":)" + vec(rho, rho, rho) + ",\"emission\":" + vec(Le, Le, Le) +
         (walls == Walls::TwoSided ? ",\"two_sided\":true" : "") + R"(}},
    "shapes":[{)" + boxMesh(Vec3(-1), Vec3(1), walls == Walls::Inward) + R"(,"material":"wall"}]})";
}

void checkEstimate(const Result& r, double expected, const std::string& what) {
  const Estimate e = imageMean(r.film, 0);
  INFO(what << ": mean " << e.mean << " +- " << e.sigma << ", expected " << expected);
  // 4 sigma of the film's own noise estimate, plus 0.2 % for the float arithmetic of long paths.
  CHECK(std::fabs(e.mean - expected) <= 4.0 * e.sigma + 2e-3 * expected);
  CHECK(e.sigma < 0.02 * expected);  // the test has power: noise well below the effects it looks for
  CHECK(r.counter(Counters::nan_samples) == 0);
  CHECK(r.counter(Counters::escaped_rays) == 0);  // the camera is inside a closed mesh
  CHECK(allFinite(r.image));
}

}  // namespace

// Without an unbiased roulette (dividing the survivors by their probability) or with MIS weights that do
// not sum to one between NEE and BSDF hits of the same emitter, the furnace is darker or brighter than
// Le / (1 - rho).
// The box's faces are one-sided emitters facing inwards: the enclosure answer holds for them too.
TEST_CASE("furnace_box_rr_mis: an emissive diffuse box around the camera converges to Le / (1 - rho)",
          "[stability][furnace]") {
  for (const char* strategy : {"mis", "light", "bsdf"}) {
    // Light-only sampling cannot use BSDF hits on the emitter: more samples for the same power.
    const Result r = renderJson(boxFurnace(0.5, 0.5, 1000, std::string(strategy) == "light" ? 512 : 64, strategy));
    checkEstimate(r, 1.0, std::string("rho 0.5 ") + strategy);
    CHECK(r.counter(Counters::russian_roulette_kills) > 0);
  }
  // rho = 0.9: paths of ~10 bounces, nearly all ended by the roulette.
  const Result r = renderJson(boxFurnace(0.9, 0.1, 1000, 128));
  checkEstimate(r, 1.0, "rho 0.9 mis");
  CHECK(r.counter(Counters::russian_roulette_kills) > 0);
}

// One-sided emission (CONTRACT §2) in the enclosure: the same box wound outward sends nothing inside,
// so the camera sees black (a kernel that emits from the back, by hit or by light sample, is not); made
// two-sided it is the furnace again. Light sampling, BSDF sampling and MIS each see only the front.
TEST_CASE("furnace_box_one_sided: an outward-facing emissive box is black inside unless two_sided",
          "[stability][furnace][emission]") {
  for (const char* strategy : {"mis", "light", "bsdf"}) {
    const Result dark = renderJson(boxFurnace(0.5, 0.5, 1000, 16, strategy, 3, Walls::Outward));
    const Estimate e = imageMean(dark.film, 0);
    INFO(strategy << ": outward one-sided box mean " << e.mean);
    CHECK(e.mean == 0.0);
    CHECK(dark.counter(Counters::nan_samples) == 0);
    const Result lit = renderJson(boxFurnace(0.5, 0.5, 1000, std::string(strategy) == "light" ? 512 : 64, strategy, 3,
                                             Walls::TwoSided));
    checkEstimate(lit, 1.0, std::string("two-sided outward box ") + strategy);
  }
}

// pbrt's RadianceMatches scene: a point light of intensity pi at the centre of a unit sphere with
// Kd = 0.5 gives E = pi, direct radiance 0.5, and 1.0 with all bounces. Without correct delta-light
// handling (no MIS weight on a delta light, 1/r^2 falloff) the image is not 1.
TEST_CASE("furnace_sphere_kd05: point light I = pi inside a Kd = 0.5 sphere gives radiance 1", "[stability][furnace]") {
  const std::string scene = R"({"film":{"width":16,"height":16},
    "camera":{"position":[0,0,0],"look_at":[0,0,-1],"up":[0,1,0],"fov_y":90},
    "render":{"spp":64,"max_depth":1000},
    "materials":{"kd":{"type":"diffuse","albedo":[0.5,0.5,0.5]}},
    "shapes":[{"type":"sphere","center":[0,0,0],"radius":1,"material":"kd"}],
    "lights":[{"type":"point","position":[0,0,0],"intensity":[3.14159265,3.14159265,3.14159265]}]})";
  const Result r = renderJson(scene);
  checkEstimate(r, 1.0, "kd 0.5 sphere, point light pi");
}

// The depth convention of CONTRACT §2 (pbrt's): max_depth D sums D + 1 terms of the series,
// L = Le (1 - rho^(D+1)) / (1 - rho): D = 1 is emission seen directly plus direct lighting at the first
// hit. An off-by-one in the depth counter, or a roulette that is not compensated within the depth cut,
// shifts these values by rho^D or more.
TEST_CASE("furnace_depth_series: max_depth D in {1,4,16} with roulette on gives (1 - rho^(D+1)) / (1 - rho)",
          "[stability][furnace]") {
  for (double rho : {0.5, 0.9}) {
    for (int D : {1, 4, 16}) {
      const Result r = renderJson(boxFurnace(rho, 1.0, D, 64, "mis", 2));
      const double expected = (1.0 - std::pow(rho, D + 1)) / (1.0 - rho);
      checkEstimate(r, expected, "rho " + std::to_string(rho) + " D " + std::to_string(D));
    }
  }
}

// Issue 28's white furnace: a sphere of base colour 1 in a uniform white environment of radiance 1
// (max_depth 64, orthographic camera) returns 1 everywhere from a correct BSDF; single-scattering GGX
// and Fresnel-coupled layering returned 0.80-0.93 (dielectric) and 0.31-0.99 (metal). The disc is read
// in rings of the normalized radius, centre (normal incidence) to rim (grazing), and a base colour of
// 0.5 is compared with the tables' analytic albedo at each pixel's angle. Raster mode shades the same
// BSDF with the same tables: within 3 % of path.
namespace {

std::string sphereFurnace(float albedo, float roughness, float metallic, const char* mode, int spp) {
  return std::string(R"({"film":{"width":48,"height":48},
    "camera":{"type":"orthographic","position":[0,0,5],"look_at":[0,0,0],"up":[0,1,0],"height":2.2},
    "render":{"mode":")") + mode + R"(","spp":)" + std::to_string(spp) + R"(,"max_depth":64},
    "materials":{"m":{"type":"microfacet","albedo":)" + vec(albedo, albedo, albedo) + R"(,"roughness":)" +
         std::to_string(roughness) + R"(,"metallic":)" + std::to_string(metallic) + R"(}},
    "shapes":[{"type":"sphere","center":[0,0,0],"radius":1,"material":"m"}],
    "lights":[{"type":"environment","radiance":[1,1,1]}]})";
}

constexpr int kRings = 5;
// Ring k holds the pixels whose centre lies at normalized radius [k/5, (k+1)/5) of the disc, except those
// within a pixel's diagonal of the rim (they see some background); `value(x, y)` is what to average.
template <class F>
std::array<double, kRings> rings(int w, F value) {
  std::array<double, kRings> sum{}, n{};
  const double pixel = 2.2 / w;
  for (int y = 0; y < w; ++y)
    for (int x = 0; x < w; ++x) {
      const double px = (x + 0.5) * pixel - 1.1, py = (y + 0.5) * pixel - 1.1;
      const double rho = std::sqrt(px * px + py * py);
      if (rho >= 1.0 - 0.75 * pixel) continue;
      const int k = std::min(kRings - 1, int(rho * kRings));
      sum[k] += value(x, y);
      n[k] += 1;
    }
  for (int k = 0; k < kRings; ++k) sum[k] /= n[k];
  return sum;
}

// The mean over pixel (x, y) of f(mu), mu the sphere's cosine to the view (8 x 8 points: the box
// filter's footprint, over which mu changes fast near the rim).
template <class F>
double pixelAverage(int w, int x, int y, F f) {
  const double pixel = 2.2 / w;
  double s = 0;
  for (int j = 0; j < 8; ++j)
    for (int i = 0; i < 8; ++i) {
      const double px = (x + (i + 0.5) / 8) * pixel - 1.1, py = (y + (j + 0.5) / 8) * pixel - 1.1;
      s += f(std::sqrt(std::max(0.0, 1.0 - px * px - py * py)));
    }
  return s / 64;
}

}  // namespace

TEST_CASE("furnace_microfacet: a white sphere in a white environment is 1 from centre to rim, path and raster",
          "[stability][furnace][energy]") {
  for (float metallic : {0.f, 1.f})
    for (float roughness : {0.05f, 0.3f, 0.6f, 1.f}) {
      const Result path = renderJson(sphereFurnace(1.f, roughness, metallic, "path", 32));
      const Result raster = renderJson(sphereFurnace(1.f, roughness, metallic, "raster", 4));
      dump(path.image, "furnace_m" + std::to_string(int(metallic)) + "_r" + std::to_string(roughness));
      const auto p = rings(48, [&](int x, int y) { return double(path.image.at(x, y).x); });
      const auto r = rings(48, [&](int x, int y) { return double(raster.image.at(x, y).x); });
      for (int k = 0; k < kRings; ++k) {
        INFO("metallic " << metallic << " roughness " << roughness << " ring " << k << ": path " << p[k] << ", raster "
                         << r[k]);
        CHECK(p[k] >= 0.98);
        CHECK(p[k] <= 1.01);
        CHECK(std::abs(r[k] / p[k] - 1.0) < 0.03);
      }
      CHECK(path.counter(Counters::nan_samples) == 0);
      const auto [pl, ph] = std::minmax_element(p.begin(), p.end());
      double rl = 1e9, rh = 0;
      for (int k = 0; k < kRings; ++k) rl = std::min(rl, r[k] / p[k]), rh = std::max(rh, r[k] / p[k]);
      std::printf("furnace metallic %.0f roughness %.2f: path rings %.4f-%.4f, raster / path %.4f-%.4f\n", metallic,
                  roughness, *pl, *ph, rl, rh);
    }
}

TEST_CASE("furnace_microfacet_albedo: base colour 0.5 renders the tables' analytic albedo, ring by ring",
          "[stability][furnace][energy]") {
  for (float metallic : {0.f, 1.f})
    for (float roughness : {0.05f, 0.3f, 0.6f, 1.f}) {
      const Result path = renderJson(sphereFurnace(0.5f, roughness, metallic, "path", 32));
      const Bsdf b = Bsdf::microfacet(Color(0.5f), roughness, metallic);
      const auto got = rings(48, [&](int x, int y) { return double(path.image.at(x, y).x); });
      const auto want = rings(48, [&](int x, int y) {
        return pixelAverage(48, x, y, [&](double mu) {
          return double(b.albedo(Vec3(float(std::sqrt(std::max(0.0, 1 - mu * mu))), 0.f, float(mu))).x);
        });
      });
      for (int k = 0; k < kRings; ++k) {
        INFO("metallic " << metallic << " roughness " << roughness << " ring " << k << ": rendered " << got[k]
                         << ", analytic " << want[k]);
        CHECK(std::abs(got[k] / want[k] - 1.0) < 0.02);
      }
      double lo = 1e9, hi = 0;
      for (int k = 0; k < kRings; ++k) lo = std::min(lo, got[k] / want[k]), hi = std::max(hi, got[k] / want[k]);
      std::printf("furnace base 0.5 metallic %.0f roughness %.2f: rendered / analytic %.4f-%.4f\n", metallic, roughness,
                  lo, hi);
    }
}
