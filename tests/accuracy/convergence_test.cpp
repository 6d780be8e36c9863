// Convergence rate (issue 7): the true error falls as spp^-1/2 with the independent sampler, and faster
// with the Owen-scrambled Sobol sampler on a smooth integrand.
#include <catch2/catch.hpp>

#include <cstdio>
#include <vector>

#include "tests/accuracy/AccuracyHarness.h"
#include "tests/trace/SceneBuilders.h"

using namespace lucent;
using namespace lucent::accuracy;

namespace {

struct Curve {
  std::vector<double> spp, error, estimate;  // estimate: the job's own, for the report
};

// True error after every pass from `fromSpp` on, against `reference` (own estimate `refError`).
Curve convergence(const SceneDesc& scene, const Image& reference, double refError, std::uint64_t fromSpp) {
  Curve c;
  renderScene(scene, [&](const Film& film, const RenderReport& r) {
    if (r.spp < fromSpp) return;
    c.spp.push_back(double(r.spp));
    c.error.push_back(trueError(film.resolve(), reference, refError));
    c.estimate.push_back(r.passes.back().error);
  });
  return c;
}

void print(const char* what, const Curve& c, double slope) {
  std::printf("%s: slope %.3f;", what, slope);
  for (std::size_t i = 0; i < c.spp.size(); ++i) std::printf(" %g:%.2e", c.spp[i], c.error[i]);
  if (!c.spp.empty()) std::printf(" (own estimate at the end %.2e)", c.estimate.back());
  std::printf("\n");
}

// A diffuse floor seen from above (orthographic, filling the film) lit by a spherical area light beside
// the view: direct lighting only, light sampling only, so every pixel integrates a smooth 4-D function
// (pixel area x the light's solid angle) with no edges in view. (A quad light is two triangles chosen by
// a discrete draw, which puts a discontinuity into the integrand.)
SceneDesc smoothScene() {
  SceneDesc s;
  s.film = {32, 32};
  s.camera.type = CameraType::Orthographic;
  s.camera.position = {0, 5, 0};
  s.camera.look_at = {0, 0, 0};
  s.camera.up = {0, 0, -1};
  s.camera.height = 2.f;
  s.render.max_depth = 1;
  s.render.light_sampling = LightStrategy::Light;
  const int floor = test::addMaterial(s, test::diffuse({0.7f, 0.7f, 0.7f}));
  const int lamp = test::addMaterial(s, test::diffuse({0.f, 0.f, 0.f}, {8.f, 8.f, 8.f}));
  test::addQuad(s, {-4, 0, 4}, {8, 0, 0}, {0, 0, -8}, floor);                  // normal +y
  test::addSphere(s, {2.f, 1.5f, 0.f}, 0.5f, lamp);                              // beside the view
  return s;
}

}  // namespace

TEST_CASE("path tracer error falls as spp^-1/2 with the independent sampler", "[accuracy][convergence]") {
  SceneDesc s = exampleScene("cornell", 32);
  s.render.sampler = SamplerType::Independent;
  s.render.spp = 2048;
  s.render.seed = 99;
  const Rendered ref = renderScene(s);
  s.render.spp = 256;
  s.render.seed = 1;
  const Curve c = convergence(s, ref.image, ref.ownError, 4);
  const double slope = logLogSlope(c.spp, c.error);
  print("independent cornell", c, slope);
  REQUIRE(c.spp.size() >= 5);
  CHECK(slope >= -0.65);
  CHECK(slope <= -0.4);
}

TEST_CASE("Sobol converges faster than spp^-1/2 on a smooth integrand", "[accuracy][convergence]") {
  SceneDesc s = smoothScene();
  s.render.spp = 256;
  std::vector<double> slopes;
  for (SamplerType sampler : {SamplerType::Independent, SamplerType::Sobol}) {
    SceneDesc r = s;
    r.render.sampler = sampler;
    r.render.spp = 8 * 256;
    r.render.seed = 1234;
    const Rendered ref = renderScene(r);
    // A Sobol reference's own estimate assumes independent samples and overstates its error; at 16x
    // the spp its share of the measured difference is negligible either way, so it is not removed.
    const double refError = sampler == SamplerType::Independent ? ref.ownError : 0.0;
    SceneDesc job = s;
    job.render.sampler = sampler;
    job.render.seed = 5;
    const Curve c = convergence(job, ref.image, refError, 4);
    REQUIRE(c.spp.size() >= 5);
    slopes.push_back(logLogSlope(c.spp, c.error));
    print(sampler == SamplerType::Sobol ? "sobol smooth" : "independent smooth", c, slopes.back());
  }
  CHECK(slopes[0] >= -0.65);
  CHECK(slopes[0] <= -0.4);
  CHECK(slopes[1] < -0.65);            // clearly steeper than Monte Carlo
  CHECK(slopes[1] < slopes[0] - 0.15);
}
