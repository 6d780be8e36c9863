#include <catch2/catch.hpp>

#include <cmath>

#include "renderer/core/Rng.h"
#include "renderer/shading/Lights.h"

using namespace lucent;

namespace {

MaterialDesc emissive(Color le, bool twoSided = false) {
  MaterialDesc m;
  m.name = "lamp";
  m.albedo.value = Color(0.f);
  m.emission = le;
  m.two_sided = twoSided;
  return m;
}

// A square of side `side` centred at (0, h, 0), parallel to the xz plane, facing down (counter-clockwise
// normal -y), plus one zero-area triangle.
ShapeDesc squareLight(float side, float h, int material) {
  ShapeDesc s;
  s.type = ShapeType::Mesh;
  const float a = 0.5f * side;
  s.mesh.positions = {{-a, h, -a}, {a, h, -a}, {a, h, a}, {-a, h, a}, {0, h, 0}, {1, h, 0}};
  s.mesh.indices = {0, 1, 2, 0, 2, 3, 4, 5, 5};  // last one degenerate
  s.material = material;
  return s;
}

// Irradiance factor of a parallel rectangle a x b seen from below one corner at distance h, as E / L.
double cornerIrradiance(double a, double b, double h) {
  const double X = a / h, Y = b / h;
  const double F = (X / std::sqrt(1 + X * X) * std::atan(Y / std::sqrt(1 + X * X)) +
                    Y / std::sqrt(1 + Y * Y) * std::atan(X / std::sqrt(1 + Y * Y))) /
                   (2.0 * M_PI);
  return M_PI * F;
}

// Monte Carlo irradiance at p with normal n from LightSet::sample().
double irradiance(const LightSet& lights, const Vec3& p, const Vec3& n, int count, std::uint64_t seed,
                  bool passNormal = false) {
  Pcg32 rng(seed);
  double acc = 0.0;
  for (int i = 0; i < count; ++i) {
    const auto s = passNormal ? lights.sample(p, n, rng.uniform(), Vec2(rng.uniform(), rng.uniform()))
                              : lights.sample(p, rng.uniform(), Vec2(rng.uniform(), rng.uniform()));
    if (!s) continue;
    REQUIRE(s->pdf > 0.f);
    REQUIRE(isFinite(s->Li));
    acc += double(s->Li.x) * std::max(0.f, glm::dot(n, s->wi)) / (s->delta ? 1.0 : double(s->pdf)) *
           (s->delta ? 1.0 / s->pdf : 1.0);
  }
  return acc / count;
}

}  // namespace

TEST_CASE("area light: irradiance from a square matches the analytic form factor within 1 %", "[lights]") {
  SceneDesc scene;
  scene.materials = {emissive(Color(2.f))};
  scene.shapes = {squareLight(2.f, 1.5f, 0)};
  const LightSet lights(scene);
  REQUIRE(lights.count() == 1);
  CHECK(lights.hasAreaLights());
  CHECK(!lights.hasDeltaLights());
  CHECK(!lights.hasEnvironment());
  CHECK(lights.isEmissive(0));
  CHECK(lights.emission(0) == Color(2.f));
  const double expected = 2.0 * 4.0 * cornerIrradiance(1.0, 1.0, 1.5);
  const double est = irradiance(lights, Vec3(0.f), Vec3(0, 1, 0), 400000, 1);
  INFO("MC " << est << " analytic " << expected);
  CHECK(est == Approx(expected).epsilon(0.01));
  // One-sided (CONTRACT §2): nothing from above, where the back of the square is seen; no sample there
  // at all (the shadow ray is never traced).
  CHECK(irradiance(lights, Vec3(0, 3.f, 0), Vec3(0, -1, 0), 1000, 2) == 0.0);
  CHECK(!lights.sample(Vec3(0, 3.f, 0), 0.5f, Vec2(0.3f, 0.7f)));
  // Two-sided: the same from above as from below.
  SceneDesc both = scene;
  both.materials = {emissive(Color(2.f), true)};
  const LightSet twoSided(both);
  const double above = irradiance(twoSided, Vec3(0, 3.f, 0), Vec3(0, -1, 0), 400000, 2);
  CHECK(above == Approx(expected).epsilon(0.01));
  CHECK(irradiance(twoSided, Vec3(0.f), Vec3(0, 1, 0), 400000, 1) == Approx(expected).epsilon(0.01));
  // Off-centre point: 4 corner rectangles with signed sizes (point below (0.5, 0, 0.25)).
  const Vec3 p(0.5f, 0.f, 0.25f);
  const double offc = 2.0 * (cornerIrradiance(0.5, 0.75, 1.5) + cornerIrradiance(0.5, 1.25, 1.5) +
                             cornerIrradiance(1.5, 0.75, 1.5) + cornerIrradiance(1.5, 1.25, 1.5));
  CHECK(irradiance(lights, p, Vec3(0, 1, 0), 400000, 3) == Approx(offc).epsilon(0.01));
}

TEST_CASE("area light: pdfArea returns exactly the density sample() used", "[lights]") {
  SceneDesc scene;
  scene.materials = {emissive(Color(1.f)), emissive(Color(3.f, 2.f, 1.f))};
  ShapeDesc sphere;
  sphere.type = ShapeType::Sphere;
  sphere.center = Vec3(3.f, 1.f, 0.f);
  sphere.radius = 0.5f;
  sphere.material = 1;
  ShapeDesc farSphere = sphere;  // small cone: exercises the Taylor branch
  farSphere.center = Vec3(0.f, 500.f, 0.f);
  farSphere.radius = 1.f;
  scene.shapes = {squareLight(1.f, 2.f, 0), sphere, farSphere};
  LightDesc point;
  point.position = Vec3(0, 4, 0);
  point.intensity = Color(5.f);
  scene.lights = {point};
  const LightSet lights(scene);
  REQUIRE(lights.count() == 4);
  float sumSel = 0.f;
  for (std::size_t i = 0; i < lights.count(); ++i) sumSel += lights.selectionProbability(i);
  CHECK(sumSel == Approx(1.f));
  Pcg32 rng(7);
  const Vec3 points[] = {Vec3(0.f), Vec3(3.f, 1.1f, 0.1f) /* inside the sphere */, Vec3(1.f, 0.5f, -2.f)};
  int areaSamples = 0;
  for (const Vec3& p : points)
    for (int i = 0; i < 20000; ++i) {
      const auto s = lights.sample(p, rng.uniform(), Vec2(rng.uniform(), rng.uniform()));
      if (!s || s->delta) continue;
      ++areaSamples;
      const float pdf = lights.pdfArea(s->shape, s->prim, p, s->pLight, s->nLight);
      REQUIRE(pdf == Approx(s->pdf).epsilon(1e-4));
      REQUIRE(glm::length(p + s->wi * s->dist - s->pLight) < 1e-4f * (1.f + s->dist));
      if (s->shape >= 1) {  // on the sphere, and (from outside) on the visible side
        const ShapeDesc& sh = scene.shapes[s->shape];
        REQUIRE(glm::length(s->pLight - sh.center) == Approx(sh.radius).epsilon(1e-4));
        if (glm::length(p - sh.center) > sh.radius) REQUIRE(glm::dot(s->pLight - sh.center, p - s->pLight) >= -1e-4f);
      }
    }
  CHECK(areaSamples > 30000);
  // Not a light, or a prim outside the distribution (the degenerate triangle): zero.
  CHECK(lights.pdfArea(0, 2, Vec3(0.f), Vec3(0.5f, 2.f, 0.f), Vec3(0, 1, 0)) == 0.f);
  CHECK(lights.pdfArea(7, 0, Vec3(0.f), Vec3(0.f, 2.f, 0.f), Vec3(0, 1, 0)) == 0.f);
  CHECK(lights.hasDeltaLights());
}

TEST_CASE("sphere light: irradiance from outside (cone) and inside (area) is analytic", "[lights]") {
  SceneDesc scene;
  scene.materials = {emissive(Color(1.5f))};
  ShapeDesc sphere;
  sphere.type = ShapeType::Sphere;
  sphere.center = Vec3(0.f, 0.f, 0.f);
  sphere.radius = 1.f;
  sphere.material = 0;
  scene.shapes = {sphere};
  const LightSet lights(scene);
  // Outside, facing the centre: E = pi L sin^2(theta_max); the cone's solid angle 2 pi (1 - cos).
  for (float d : {1.5f, 3.f, 100.f}) {
    const Vec3 p(0.f, 0.f, d);
    const double sin2 = 1.0 / (double(d) * d);
    const double e = irradiance(lights, p, Vec3(0, 0, -1), 200000, 11);
    INFO("distance " << d);
    CHECK(e == Approx(M_PI * 1.5 * sin2).epsilon(0.01));
    const auto s = lights.sample(p, 0.5f, Vec2(0.3f, 0.6f));
    REQUIRE(s);
    const double solidAngle = 2 * M_PI * (1 - std::sqrt(1 - sin2));
    CHECK(1.0 / s->pdf == Approx(solidAngle).epsilon(d > 50 ? 1e-3 : 1e-4));
  }
  // Inside, every direction sees the sphere's inner side: nothing for a one-sided (outward) sphere,
  // E = pi L for a two-sided one.
  const Vec3 in(0.2f, -0.3f, 0.1f), nIn = glm::normalize(Vec3(1, 1, 0));
  CHECK(irradiance(lights, in, nIn, 1000, 12) == 0.0);
  SceneDesc both = scene;
  both.materials = {emissive(Color(1.5f), true)};
  const LightSet twoSided(both);
  CHECK(irradiance(twoSided, in, nIn, 200000, 12) == Approx(M_PI * 1.5).epsilon(0.01));
  CHECK(irradiance(twoSided, Vec3(0.f, 0.f, 3.f), Vec3(0, 0, -1), 200000, 11) == Approx(M_PI * 1.5 / 9.0).epsilon(0.01));
}

TEST_CASE("emitted(): the front side only (counter-clockwise normal, sphere outside) unless two_sided", "[lights]") {
  SceneDesc scene;
  scene.materials = {emissive(Color(2.f)), emissive(Color(3.f), true)};
  ShapeDesc sphere;
  sphere.type = ShapeType::Sphere;
  sphere.center = Vec3(5.f, 0.f, 0.f);
  sphere.radius = 1.f;
  sphere.material = 0;
  ShapeDesc twoSidedSquare = squareLight(1.f, 2.f, 1);
  scene.shapes = {squareLight(1.f, 2.f, 0), sphere, twoSidedSquare};
  const LightSet lights(scene);
  const Vec3 q(0.1f, 2.f, 0.1f);
  for (int prim : {0, 1}) {
    CHECK(lights.emitted(0, prim, q, Vec3(0, -1, 0)) == Color(2.f));       // below: the front
    CHECK(lights.emitted(0, prim, q, Vec3(0.3f, -0.1f, 0)) == Color(2.f));  // any length, grazing
    CHECK(lights.emitted(0, prim, q, Vec3(0, 1, 0)) == Color(0.f));        // above: the back
    CHECK(lights.emitted(2, prim, q, Vec3(0, 1, 0)) == Color(3.f));
    CHECK(lights.emitted(2, prim, q, Vec3(0, -1, 0)) == Color(3.f));
  }
  const Vec3 top(5.f, 1.f, 0.f);
  CHECK(lights.emitted(1, 0, top, Vec3(0, 1, 0)) == Color(2.f));    // outside
  CHECK(lights.emitted(1, 0, top, Vec3(0, -1, 0)) == Color(0.f));   // inside
  CHECK(lights.emitted(7, 0, top, Vec3(0, 1, 0)) == Color(0.f));    // not a shape
  // Selection by power: pi A Le per emitting side. Square 1 x 1 of 2 (one side: 2 pi), sphere of area
  // 4 pi of 2 (8 pi^2), two-sided square of 3 (6 pi): half by power, half uniform.
  const double p[3] = {2 * M_PI, 8 * M_PI * M_PI, 6 * M_PI}, total = p[0] + p[1] + p[2];
  for (int i = 0; i < 3; ++i)
    CHECK(lights.selectionProbability(std::size_t(i)) == Approx(0.5 * p[i] / total + 0.5 / 3).epsilon(1e-4));
}

TEST_CASE("environment light: pdf integrates to one - cosine sampling gives pi L", "[lights]") {
  SceneDesc scene;
  LightDesc env;
  env.type = LightType::Environment;
  env.radiance = Color(0.7f);
  scene.lights = {env};
  const LightSet lights(scene);
  CHECK(lights.hasEnvironment());
  CHECK(lights.environment(Vec3(0, 1, 0)) == Color(0.7f));
  const Vec3 n = glm::normalize(Vec3(0.3f, 0.9f, -0.2f));
  double iu = 0.0, ic = 0.0;
  const int T = 200, P = 400;
  for (int i = 0; i < T; ++i)
    for (int j = 0; j < P; ++j) {
      const double th = (i + 0.5) * M_PI / T, ph = (j + 0.5) * 2 * M_PI / P;
      const Vec3 w(float(std::sin(th) * std::cos(ph)), float(std::sin(th) * std::sin(ph)), float(std::cos(th)));
      const double dw = std::sin(th) * (M_PI / T) * (2 * M_PI / P);
      iu += lights.pdfEnvironment(Vec3(0.f), w) * dw;
      ic += lights.pdfEnvironment(Vec3(0.f), n, w) * dw;
    }
  CHECK(iu == Approx(1.0).epsilon(1e-3));
  CHECK(ic == Approx(1.0).epsilon(1e-3));
  // Uniform: E = pi L with noise; cosine-weighted about n: exactly pi L per sample.
  CHECK(irradiance(lights, Vec3(0.f), n, 200000, 5) == Approx(M_PI * 0.7).epsilon(0.01));
  CHECK(irradiance(lights, Vec3(0.f), n, 1000, 6, true) == Approx(M_PI * 0.7).epsilon(1e-5));
  Pcg32 rng(3);
  for (int i = 0; i < 1000; ++i) {
    const auto s = lights.sample(Vec3(0.f), n, rng.uniform(), Vec2(rng.uniform(), rng.uniform()));
    REQUIRE(s);
    REQUIRE(s->pdf == Approx(lights.pdfEnvironment(Vec3(0.f), n, s->wi)).epsilon(1e-5));
    REQUIRE(std::isinf(s->dist));
  }
}

TEST_CASE("delta lights: point I/r^2, directional E - selection half by power, half uniform", "[lights]") {
  SceneDesc scene;
  LightDesc a, b, dir;
  a.position = Vec3(0, 2, 0);
  a.intensity = Color(1.f);
  b.position = Vec3(0, -4, 0);
  b.intensity = Color(3.f);
  b.shadows = false;
  scene.lights = {a, b};
  const LightSet lights(scene);
  // Powers 1:3 -> 0.5 * (0.25, 0.75) + 0.5 * (0.5, 0.5).
  CHECK(lights.selectionProbability(0) == Approx(0.375f));
  CHECK(lights.selectionProbability(1) == Approx(0.625f));
  const auto s0 = lights.sample(Vec3(0.f), 0.1f, Vec2(0.5f));
  REQUIRE(s0);
  CHECK(s0->delta);
  CHECK(s0->Li.x == Approx(1.f / 4.f));
  CHECK(s0->pdf == Approx(0.375f));
  CHECK(s0->dist == Approx(2.f));
  CHECK(s0->castsShadows);
  const auto s1 = lights.sample(Vec3(0.f), 0.9f, Vec2(0.5f));
  REQUIRE(s1);
  CHECK(s1->Li.x == Approx(3.f / 16.f));
  CHECK(s1->wi.y == Approx(-1.f));
  CHECK(!s1->castsShadows);
  CHECK(!lights.sample(Vec3(0, 2, 0), 0.1f, Vec2(0.5f)));  // at the light itself: no direction

  SceneDesc s2;
  dir.type = LightType::Directional;
  dir.direction = glm::normalize(Vec3(0, -1, 1));
  dir.irradiance = Color(2.f);
  s2.lights = {dir};
  const LightSet dl(s2);
  const auto d = dl.sample(Vec3(5.f), 0.5f, Vec2(0.5f));
  REQUIRE(d);
  CHECK(d->Li == Color(2.f));
  CHECK(glm::length(d->wi - glm::normalize(Vec3(0, 1, -1))) < 1e-6f);
  CHECK(std::isinf(d->dist));
}

TEST_CASE("degenerate emitters are not lights and never produce NaN", "[lights]") {
  SceneDesc scene;
  scene.materials = {emissive(Color(1.f))};
  ShapeDesc tri;
  tri.mesh.positions = {{0, 0, 0}, {1, 0, 0}, {2, 0, 0}};  // collinear
  tri.mesh.indices = {0, 1, 2, 0, 0, 1};
  tri.material = 0;
  ShapeDesc dot;
  dot.type = ShapeType::Sphere;
  dot.radius = 0.f;
  dot.material = 0;
  scene.shapes = {tri, dot};
  const LightSet lights(scene);
  CHECK(lights.empty());
  CHECK(!lights.hasAreaLights());
  CHECK(!lights.isEmissive(0));
  CHECK(!lights.isEmissive(1));
  CHECK(!lights.sample(Vec3(0, 1, 0), 0.5f, Vec2(0.5f)));
  CHECK(lights.pdfArea(0, 0, Vec3(0, 1, 0), Vec3(0.5f, 0, 0), Vec3(0, 1, 0)) == 0.f);
  CHECK(lights.pdfArea(1, 0, Vec3(0, 1, 0), Vec3(0.f), Vec3(0, 1, 0)) == 0.f);
  CHECK(lights.environment(Vec3(0, 1, 0)) == Color(0.f));
  CHECK(lights.pdfEnvironment(Vec3(0.f), Vec3(0, 1, 0)) == 0.f);
}
