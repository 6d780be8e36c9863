// Analytic radiance: every kernel against a closed-form answer (pbrt integrators_test style).
#include <catch2/catch.hpp>

#include "tests/trace/SceneBuilders.h"
#include "tests/trace/TraceHarness.h"

using namespace lucent;
using namespace lucent::test;

namespace {

SceneDesc orthoDown(int res, float height, float camY = 5.f) {
  SceneDesc s;
  s.film = {res, res};
  s.camera.type = CameraType::Orthographic;
  s.camera.position = {0, camY, 0};
  s.camera.look_at = {0, 0, 0};
  s.camera.up = {0, 0, -1};
  s.camera.height = height;
  return s;
}

// The world point under film position (px, py) of orthoDown(res, height): x right, -z up the image.
Vec3 groundPoint(float px, float py, int res, float height) {
  return {(px / res - 0.5f) * height, 0.f, (py / res - 0.5f) * height};
}

}  // namespace

TEST_CASE("diffuse plane under a point light matches rho I cos / (pi r^2) at every pixel", "[trace][analytic]") {
  const int res = 32;
  const float H = 4.f, rho = 0.6f, I = 10.f, h = 1.5f;
  SceneDesc s = orthoDown(res, H);
  s.render.spp = 64;
  s.render.max_depth = 1;
  const int m = addMaterial(s, diffuse(Color(rho)));
  addQuad(s, {-3, 0, 3}, {6, 0, 0}, {0, 0, -6}, m);
  LightDesc l;
  l.type = LightType::Point;
  l.position = {0.3f, h, -0.2f};
  l.intensity = Color(I);
  s.lights.push_back(l);
  const Rendered r = renderTrace(s);
  double worst = 0;
  for (int y = 0; y < res; ++y)
    for (int x = 0; x < res; ++x) {
      // The box-filtered pixel: the exact radiance integrated over the pixel's area (16x16 midpoints).
      double ref = 0;
      for (int j = 0; j < 16; ++j)
        for (int i = 0; i < 16; ++i) {
          const Vec3 p = groundPoint(x + (i + 0.5f) / 16.f, y + (j + 0.5f) / 16.f, res, H);
          const Vec3 d = l.position - p;
          const double r2 = glm::dot(d, d), cosT = d.y / std::sqrt(r2);
          ref += rho * I * cosT / (kPi * r2);
        }
      ref /= 256.0;
      const double v = r.image.at(x, y).x;
      worst = std::max(worst, std::fabs(v - ref) / ref);
    }
  INFO("worst relative pixel error " << worst);
  CHECK(worst < 0.01);
  CHECK(r.counters[Counters::shadow_rays] > 0);
  CHECK(r.counters[Counters::nan_samples] == 0);
}

TEST_CASE("convex diffuse sphere under a constant environment has radiance rho L_env", "[trace][analytic]") {
  const int res = 32;
  const float rho = 0.5f;
  const Color Lenv(0.8f, 1.0f, 1.2f);
  SceneDesc s = orthoDown(res, 2.5f);
  s.render.spp = 64;
  s.render.max_depth = 4;
  addSphere(s, {0, 0, 0}, 1.f, addMaterial(s, diffuse(Color(rho))));
  LightDesc env;
  env.type = LightType::Environment;
  env.radiance = Lenv;
  s.lights.push_back(env);
  const Rendered r = renderTrace(s);
  double worst = 0;
  int inside = 0;
  for (int y = 0; y < res; ++y)
    for (int x = 0; x < res; ++x) {
      // Only pixels whose whole area lies on the sphere's disc (the rest mix sphere and background).
      bool allIn = true, allOut = true;
      for (int c = 0; c < 4; ++c) {
        const Vec3 p = groundPoint(float(x + (c & 1)), float(y + (c >> 1)), res, 2.5f);
        const bool in = p.x * p.x + p.z * p.z < 1.f;
        allIn &= in, allOut &= !in;
      }
      const Color v = r.image.at(x, y);
      if (allIn) {
        ++inside;
        for (int k = 0; k < 3; ++k) worst = std::max(worst, double(std::fabs(v[k] - rho * Lenv[k]) / (rho * Lenv[k])));
      } else if (allOut) {
        for (int k = 0; k < 3; ++k) CHECK(v[k] == Approx(Lenv[k]).epsilon(1e-6));
      }
    }
  INFO("worst relative pixel error " << worst << " over " << inside << " pixels");
  CHECK(inside > 400);
  CHECK(worst < 0.01);
}

namespace {
// Camera at the centre of a closed diffuse sphere of albedo rho that emits Le everywhere: a two-sided
// emitter, since a sphere's front (CONTRACT §2) is its outside.
SceneDesc furnace(float rho, float Le, int maxDepth, int spp) {
  SceneDesc s;
  s.film = {16, 16};
  s.camera.position = {0, 0, 0};
  s.camera.look_at = {0, 0, -1};
  s.camera.fov_y = 60.f;
  s.render.spp = spp;
  s.render.max_depth = maxDepth;
  s.render.rr_depth = 3;
  MaterialDesc m = diffuse(Color(rho), Color(Le));
  m.two_sided = true;
  addSphere(s, {0, 0, 0}, 1.f, addMaterial(s, m));
  return s;
}
}  // namespace

TEST_CASE("furnace: a closed emissive diffuse sphere converges to Le / (1 - rho) with Russian roulette",
          "[trace][analytic][furnace]") {
  const float rho = 0.5f, Le = 0.5f;
  const Rendered r = renderTrace(furnace(rho, Le, 1000, 256));
  const double mean = meanOf(r.image);
  INFO("mean " << mean);
  CHECK(mean == Approx(Le / (1 - rho)).epsilon(0.01));
  CHECK(r.counters[Counters::russian_roulette_kills] > 0);
}

TEST_CASE("furnace depth series: max_depth D gives (1 - rho^(D+1)) / (1 - rho) Le", "[trace][analytic][furnace]") {
  for (float rho : {0.5f, 0.9f}) {
    for (int D : {1, 4, 16}) {
      SceneDesc s = furnace(rho, 1.f, D, 64);
      s.render.rr_depth = 1000;  // no roulette: the depth cut alone
      const Rendered r = renderTrace(s);
      const double expected = (1.0 - std::pow(rho, D + 1)) / (1.0 - rho);
      const double mean = meanOf(r.image);
      INFO("rho " << rho << " D " << D << " mean " << mean << " expected " << expected);
      CHECK(mean == Approx(expected).epsilon(0.01));
    }
  }
}

TEST_CASE("MIS, light-only and BSDF-only sampling agree on an area-light scene", "[trace][analytic][mis]") {
  SceneDesc s;
  s.film = {24, 24};
  s.camera.position = {0, 1, 3.5f};
  s.camera.look_at = {0, 0.5f, 0};
  s.render.spp = 256;
  s.render.max_depth = 3;
  const int white = addMaterial(s, diffuse(Color(0.7f)));
  const int lamp = addMaterial(s, diffuse(Color(0.f), Color(6.f)));
  addQuad(s, {-2, 0, 2}, {4, 0, 0}, {0, 0, -4}, white);
  addQuad(s, {-0.5f, 2, -0.5f}, {1, 0, 0}, {0, 0, 1}, lamp);  // faces down (normal a x b = -y)
  addSphere(s, {0.2f, 0.5f, 0}, 0.5f, white);
  double means[3];
  for (int k = 0; k < 3; ++k) {
    s.render.light_sampling = LightStrategy(k);
    means[k] = meanOf(renderTrace(s).image);
  }
  INFO("mis " << means[0] << " bsdf " << means[1] << " light " << means[2]);
  CHECK(means[1] == Approx(means[0]).epsilon(0.02));
  CHECK(means[2] == Approx(means[0]).epsilon(0.02));
}

TEST_CASE("Whitted: a mirror reflects the analytic value", "[trace][analytic][whitted]") {
  SceneDesc s = orthoDown(16, 2.f);
  s.render.mode = RenderMode::Whitted;
  s.render.spp = 4;
  s.render.max_depth = 4;
  const Color albedo(0.8f, 0.6f, 0.4f);
  addQuad(s, {-3, 0, 3}, {6, 0, 0}, {0, 0, -6}, addMaterial(s, mirror(albedo)));
  LightDesc env;
  env.type = LightType::Environment;
  env.radiance = Color(2.f);
  s.lights.push_back(env);
  const Rendered r = renderTrace(s);
  for (int y = 0; y < 16; ++y)
    for (int x = 0; x < 16; ++x)
      for (int k = 0; k < 3; ++k) REQUIRE(r.image.at(x, y)[k] == Approx(2.f * albedo[k]).epsilon(1e-4));
  CHECK(r.counters[Counters::specular_events] == 16u * 16u * 4u);
}

TEST_CASE("Whitted: a diffuse plane under a point light matches the path tracer's direct light", "[trace][whitted]") {
  SceneDesc s = orthoDown(8, 2.f);
  s.render.mode = RenderMode::Whitted;
  s.render.spp = 1;
  addQuad(s, {-3, 0, 3}, {6, 0, 0}, {0, 0, -6}, addMaterial(s, diffuse(Color(0.5f))));
  LightDesc l;
  l.position = {0, 1, 0};
  l.intensity = Color(3.f);
  s.lights.push_back(l);
  const Rendered r = renderTrace(s);
  // Pixel (3, 3) centre without jitter (1 spp: no antialiasing in the full plan? it jitters): check the
  // mean over the image against the exact average instead.
  double ref = 0;
  for (int y = 0; y < 8; ++y)
    for (int x = 0; x < 8; ++x) {
      const Vec3 p = groundPoint(x + 0.5f, y + 0.5f, 8, 2.f);
      const Vec3 d = l.position - p;
      const double r2 = glm::dot(d, d);
      ref += 0.5 * 3.0 * (d.y / std::sqrt(r2)) / (kPi * r2);
    }
  ref /= 64.0;
  CHECK(meanOf(r.image) == Approx(ref).epsilon(0.05));
}
