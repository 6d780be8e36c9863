// Furnaces: closed enclosures whose radiance is known in closed form, rendered end to end (JSON ->
// parser -> RenderSession -> render()) with Russian roulette, MIS and area-light NEE all on. These
// complement tests/trace/analytic_test.cpp (a sphere enclosure, roulette off for the depth series) with a
// triangle-mesh enclosure, where the emitter is an area light sampled by NEE and weighted by MIS.
#include <catch2/catch.hpp>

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
