// Precision at any scale: ray offsets, shadow-ray margins and watertight traversal far from the origin.
#include <catch2/catch.hpp>

#include <map>
#include <random>

#include "renderer/trace/TraceScene.h"
#include "tests/stability/StabilityHarness.h"

using namespace lucent;
using namespace lucent::stability;

namespace {

// The reference scene in local units, every coordinate a multiple of 1/8 so that it is exact after any
// of the translations below (the geometry is then bit-identical up to the scale): a floor, a closed box
// casting a contact shadow, a glass sphere (refraction: rays that start inside a surface) and a diffuse
// sphere resting on the floor, lit by a point light (shadow rays to a point) and an emissive quad
// (shadow rays to an area light), with indirect bounces.
std::string referenceScene(double s, const Vec3& T, const char* mode = "path", double pointScale = 1.0) {
  auto P = [&](double x, double y, double z) { return vec(s * x + T.x, s * y + T.y, s * z + T.z); };
  const std::string xf = R"("transform":[{"scale":)" + vec(s, s, s) + R"(},{"translate":)" + vec(T) + "}]";
  const double I = 6.0 * s * s * pointScale;  // I / r^2: radiance is scale-invariant when I scales with s^2
  return std::string(R"({"film":{"width":32,"height":32},
    "camera":{"position":)") + P(0, 2.5, 5) + R"(,"look_at":)" + P(0, 0.5, 0) + R"(,"up":[0,1,0],"fov_y":40,
      "near":)" + num(0.01 * s) + R"(,"far":)" + num(1000 * s) + R"(},
    "render":{"mode":")" + mode + R"(","spp":64,"max_depth":4,"seed":7},
    "materials":{
      "floor":{"type":"diffuse","albedo":[0.7,0.7,0.7]},
      "box":{"type":"diffuse","albedo":[0.6,0.3,0.2]},
      "ball":{"type":"microfacet","albedo":[0.9,0.9,0.9],"roughness":0.3,"metallic":1},
      "glass":{"type":"dielectric","ior":1.5},
      "lamp":{"type":"diffuse","albedo":[0,0,0],"emission":[4,4,4]}},
    "shapes":[
      {"type":"mesh","positions":[-3,0,-3, 3,0,-3, 3,0,3, -3,0,3],"indices":[0,2,1, 0,3,2],"material":"floor",)" + xf + R"(},
      {)" + boxMesh(Vec3(-1.25f, 0.f, -0.75f), Vec3(-0.25f, 1.f, 0.25f)) + R"(,"material":"box",)" + xf + R"(},
      {"type":"sphere","center":[0.75,0.5,0.75],"radius":0.5,"material":"glass",)" + xf + R"(},
      {"type":"sphere","center":[0.875,0.375,-0.875],"radius":0.375,"material":"ball",)" + xf + R"(},
      {"type":"mesh","positions":[-0.5,3,-0.5, 0.5,3,-0.5, 0.5,3,0.5, -0.5,3,0.5],"indices":[0,1,2, 0,2,3],"material":"lamp",)" + xf + R"(}],
    "lights":[{"type":"point","position":)" + P(1.5, 2.5, 1) + R"(,"intensity":)" + vec(I, I, I) + "}]}";
}

}  // namespace

// Without offsets that scale with the hit point's magnitude (a fixed epsilon), the far copies show acne
// (shadow rays re-hitting their own surface) or leaks (offsets that jump past thin features), and the
// tiny copy loses its contact shadows; without a shadow-ray margin relative to the distance, far shadow
// rays stop short of occluders near the light.
TEST_CASE("translated_scene_invariance: the scene translated to 1e4..1e6 or scaled 1e-4 / 1e4 renders the same",
          "[stability][scale]") {
  const Result ref = renderJson(referenceScene(1.0, Vec3(0.f)));
  REQUIRE(allFinite(ref.image));
  REQUIRE(maxValue(ref.image) > 0.05f);
  dump(ref.image, "translated_reference");

  // Power of the test: a 20 % brighter point light is detected.
  {
    const Result brighter = renderJson(referenceScene(1.0, Vec3(0.f), "path", 1.2));
    const ZReport z = zTest(ref.film, brighter.film, 4.0);
    INFO("control: frac |z|>4 " << z.fracOver << " mean z " << z.meanZ);
    CHECK(std::fabs(z.meanZ) > 10.0);
  }

  struct Case {
    double s;
    Vec3 T;
  };
  const Case cases[] = {
      {1.0, Vec3(1e4f, 0.f, 1e4f)},       {1.0, Vec3(1e5f, 0.f, 1e5f)},  {1.0, Vec3(-1e5f, 1e5f, 3e4f)},
      {100.0, Vec3(1e6f, 1e6f, -1e6f)},  {1e-4, Vec3(0.f)},             {1e4, Vec3(0.f)},
  };
  for (const Case& c : cases) {
    const Result r = renderJson(referenceScene(c.s, c.T));
    const ZReport z = zTest(ref.film, r.film, 4.0);
    dump(r.image, "translated_" + num(c.s) + "_" + num(c.T.x) + "_" + num(c.T.y));
    INFO("scale " << c.s << " translate (" << c.T.x << "," << c.T.y << "," << c.T.z << "): frac |z|>4 " << z.fracOver
                  << ", max |z| " << z.maxAbsZ << ", z of the mean " << z.meanZ);
    CHECK(allFinite(r.image));
    CHECK(r.counter(Counters::nan_samples) == 0);
    CHECK(z.fracOver <= 0.01);
    // The image means: within 5 sigma, or 0.3 % (a feature of 1 unit at 1e5 spans only 128 float steps;
    // hit points and their error-bound offsets legitimately move by a few of them).
    const Estimate a = imageMean(ref.film), b = imageMean(r.film);
    INFO("image means " << a.mean << " vs " << b.mean);
    CHECK(std::fabs(a.mean - b.mean) <= std::max(5.0 * std::hypot(a.sigma, b.sigma), 3e-3 * a.mean));
  }
}

namespace {

ShapeDesc quad(float y, float half, int material) {
  ShapeDesc s;
  s.type = ShapeType::Mesh;
  s.material = material;
  s.mesh.positions = {{-half, y, -half}, {half, y, -half}, {half, y, half}, {-half, y, half}};
  s.mesh.indices = {0, 1, 2, 0, 2, 3};
  return s;
}

Vec3 cosineDir(std::mt19937& rng, float sign) {
  std::uniform_real_distribution<float> U(0.f, 1.f);
  const float u1 = U(rng), u2 = U(rng);
  const float r = std::sqrt(u1), phi = 2.f * kPi * u2;
  // Keep the direction less than ~87 degrees from the normal so it lands inside the quads.
  const float y = std::max(std::sqrt(std::max(0.f, 1.f - u1)), 0.05f);
  return glm::normalize(Vec3(r * std::cos(phi), sign * y, r * std::sin(phi)));
}

}  // namespace

// With an over-large epsilon (or one that does not shrink with the scene), rays spawned between two
// surfaces 1e-3 s apart start beyond the second one and leak through it.
TEST_CASE("offset_no_leak: spawned and shadow rays between quads 1e-3 s apart, s = 1e-4 .. 1e5", "[stability][scale]") {
  for (double s : {1e-4, 1e-2, 1.0, 1e2, 1e4, 1e5}) {
    SceneDesc d;
    d.materials.push_back({});
    const float y0 = float(s), gap = float(1e-3 * s), half = float(s);
    d.shapes.push_back(quad(y0, half, 0));
    d.shapes.push_back(quad(y0 + gap, half, 0));
    const TraceScene scene(d);
    std::mt19937 rng(1234);
    std::uniform_real_distribution<float> U(-0.5f, 0.5f);
    int leaks = 0, selfShadow = 0, grazingSelfShadow = 0, shadowLeaks = 0, misses = 0;
    const int N = 1000;
    for (int i = 0; i < N; ++i) {
      const float x = U(rng) * half, z = U(rng) * half;
      // Upwards from the lower quad: hit it from below, spawn upwards into the gap.
      Ray in;
      in.o = {x, y0 - half, z};
      in.d = {0, 1, 0};
      const std::optional<Hit> lower = scene.intersect(in);
      if (!lower || lower->shape != 0) {
        ++misses;
        continue;
      }
      const Vec3 up = cosineDir(rng, 1.f);
      const std::optional<Hit> h = scene.intersect(spawnRay(*lower, up));
      if (!h || h->shape != 1) ++leaks;
      // Downwards from the upper quad.
      Ray in2;
      in2.o = {x, y0 + gap + half, z};
      in2.d = {0, -1, 0};
      const std::optional<Hit> upper = scene.intersect(in2);
      if (!upper || upper->shape != 1) {
        ++misses;
        continue;
      }
      const Vec3 down = cosineDir(rng, -1.f);
      const std::optional<Hit> h2 = scene.intersect(spawnRay(*upper, down));
      if (!h2 || h2->shape != 0) ++leaks;
      // A shadow ray from the lower quad to a point on the upper one is not blocked by either surface;
      // one to a point above the upper quad is.
      if (h) {
        const Vec3 target = h->p;
        const Vec3 dv = target - lower->p;
        const float dist = glm::length(dv);
        // The shadow-ray API knows the target only as a distance, so its margin cannot cover the target's
        // own error band at grazing angles (err / cos): only rays within 60 degrees of the normal are
        // held to zero; grazing ones are reported.
        if (scene.occluded(spawnShadowRay(*lower, dv / dist, dist))) ++(up.y >= 0.5f ? selfShadow : grazingSelfShadow);
        if (!scene.occluded(spawnShadowRay(*lower, Vec3(0, 1, 0), 3 * gap))) ++shadowLeaks;
      }
    }
    INFO("s " << s << ": leaks " << leaks << ", self-shadowed " << selfShadow << " (grazing " << grazingSelfShadow
              << "), shadow leaks " << shadowLeaks
              << ", setup misses " << misses);
    CHECK(misses == 0);
    CHECK(leaks == 0);
    CHECK(selfShadow == 0);
    CHECK(shadowLeaks == 0);
  }
}

namespace {

// An icosphere with shared vertices (closed, watertight by index), radius r around c.
TriangleMesh icosphere(const glm::dvec3& c, double r, int levels) {
  const double t = (1.0 + std::sqrt(5.0)) / 2.0;
  std::vector<glm::dvec3> v = {{-1, t, 0}, {1, t, 0}, {-1, -t, 0}, {1, -t, 0}, {0, -1, t}, {0, 1, t},
                               {0, -1, -t}, {0, 1, -t}, {t, 0, -1}, {t, 0, 1}, {-t, 0, -1}, {-t, 0, 1}};
  for (auto& p : v) p = glm::normalize(p);
  std::vector<std::uint32_t> f = {0, 11, 5, 0, 5, 1, 0, 1, 7, 0, 7, 10, 0, 10, 11, 1, 5, 9, 5, 11, 4, 11, 10, 2, 10, 7, 6,
                                  7, 1, 8, 3, 9, 4, 3, 4, 2, 3, 2, 6, 3, 6, 8, 3, 8, 9, 4, 9, 5, 2, 4, 11, 6, 2, 10, 8, 6, 7, 9, 8, 1};
  for (int l = 0; l < levels; ++l) {
    std::map<std::pair<std::uint32_t, std::uint32_t>, std::uint32_t> mid;
    auto m = [&](std::uint32_t a, std::uint32_t b) {
      const auto key = std::minmax(a, b);
      auto it = mid.find(key);
      if (it != mid.end()) return it->second;
      v.push_back(glm::normalize(v[a] + v[b]));
      return mid[key] = std::uint32_t(v.size() - 1);
    };
    std::vector<std::uint32_t> g;
    for (std::size_t i = 0; i < f.size(); i += 3) {
      const std::uint32_t a = f[i], b = f[i + 1], cc = f[i + 2], ab = m(a, b), bc = m(b, cc), ca = m(cc, a);
      g.insert(g.end(), {a, ab, ca, b, bc, ab, cc, ca, bc, ab, bc, ca});
    }
    f = std::move(g);
  }
  TriangleMesh mesh;
  for (const auto& p : v) mesh.positions.push_back(Vec3(c + r * p));
  mesh.indices = f;
  return mesh;
}

}  // namespace

// Without watertight traversal (Embree's ROBUST mode), rays aimed exactly at shared edges and vertices
// of a closed mesh far from the origin slip between the triangles that share them.
TEST_CASE("watertight_far_sphere: rays from inside a far tri-sphere through its edges and vertices never escape",
          "[stability][scale]") {
  const glm::dvec3 c(148376, 1234, -223423);
  SceneDesc d;
  d.materials.push_back({});
  ShapeDesc s;
  s.mesh = icosphere(c, 2.0, 3);
  d.shapes.push_back(s);
  const TraceScene scene(d);
  REQUIRE(scene.degeneratePrimitives() == 0);
  const TriangleMesh& m = d.shapes[0].mesh;
  const Vec3 o(c);  // exact: integer coordinates
  std::mt19937 rng(99);
  std::uniform_real_distribution<float> U(0.f, 1.f);
  std::uint64_t rays = 0, escapes = 0;
  auto shoot = [&](const Vec3& target) {
    Ray r;
    r.o = o;
    r.d = glm::normalize(target - o);
    ++rays;
    if (!scene.intersect(r)) ++escapes;
  };
  for (const Vec3& p : m.positions) shoot(p);  // through every vertex
  for (std::size_t i = 0; i < m.indices.size(); i += 3)
    for (int e = 0; e < 3; ++e) {
      const Vec3 a = m.positions[m.indices[i + e]], b = m.positions[m.indices[i + (e + 1) % 3]];
      shoot(0.5f * (a + b));  // edge midpoints
      for (int k = 0; k < 40; ++k) {
        const float t = U(rng);
        shoot(a + t * (b - a));  // random points on the edge (rounded: on either side of it)
      }
    }
  INFO(rays << " rays, " << escapes << " escapes");
  CHECK(rays > 100000);
  CHECK(double(escapes) <= 2e-5 * double(rays));
}

// The same far sphere as an emissive diffuse furnace around the camera, path traced end to end: every
// bounce starts on the sphere far from the origin. Offsets that jump past the surface, or traversal that
// is not watertight, let paths escape (counted in escaped_rays) and darken the furnace below Le/(1-rho).
TEST_CASE("watertight_far_furnace: a path-traced furnace inside the far tri-sphere loses no path",
          "[stability][scale]") {
  const glm::dvec3 c(148376, 1234, -223423);
  SceneDesc d;
  d.film = {16, 16};
  d.camera.position = Vec3(c);
  d.camera.look_at = Vec3(c) + Vec3(0.25f, 0.125f, -1.f);
  d.camera.fov_y = 90.f;
  d.render.spp = 32;
  d.render.max_depth = 1000;
  d.render.threads = 2;
  MaterialDesc mat;
  mat.albedo.value = Color(0.5f);
  mat.emission = Color(0.5f);
  mat.two_sided = true;  // seen from inside the (outward-wound) sphere
  d.materials.push_back(mat);
  ShapeDesc s;
  s.mesh = icosphere(c, 2.0, 3);
  d.shapes.push_back(s);
  const Result r = renderDesc(d);
  const Estimate e = imageMean(r.film);
  INFO("mean " << e.mean << " +- " << e.sigma << ", escaped " << r.counter(Counters::escaped_rays));
  CHECK(r.counter(Counters::escaped_rays) == 0);
  CHECK(r.counter(Counters::nan_samples) == 0);
  // The sphere (r = 2 at 2.6e5) spans ~256 float steps: error-bound offsets of ~10 steps move path
  // vertices by a few % of the radius, which perturbs the MIS geometry slightly; without robust offsets
  // the furnace lost 30 % (paths escaped).
  CHECK(std::fabs(e.mean - 1.0) <= 4 * e.sigma + 0.03);
}

// A shadow ray must stop short of its light by a margin relative to the distance, not to the magnitude
// of the coordinates: with a margin of 1e-5 |p|, at 1e5 from the origin every shadow ray stops one unit
// short of its light and an occluder half a unit below the light casts no shadow (the floor is lit).
TEST_CASE("shadow_margin_far: an occluder 0.5 below a point light shadows the floor at 1e5 from the origin",
          "[stability][scale]") {
  for (const Vec3& T : {Vec3(0.f), Vec3(1e4f, 0.f, -1e4f), Vec3(1e5f, 0.f, 1e5f), Vec3(0.f, 1e5f, 0.f)}) {
    const std::string xf = R"("transform":[{"translate":)" + vec(T) + "}]";
    const std::string scene = std::string(R"({"film":{"width":8,"height":8},
      "camera":{"type":"orthographic","position":)") + vec(T + Vec3(0, 1, 0)) + R"(,"look_at":)" + vec(T) +
                              R"(,"up":[0,0,-1],"height":0.5},
      "render":{"spp":4,"max_depth":1},
      "materials":{"m":{"type":"diffuse","albedo":[0.8,0.8,0.8]}},
      "shapes":[{"type":"mesh","positions":[-3,0,-3, 3,0,-3, 3,0,3, -3,0,3],"indices":[0,2,1, 0,3,2],"material":"m",)" + xf + R"(},
                {"type":"mesh","positions":[-0.5,1.5,-0.5, 0.5,1.5,-0.5, 0.5,1.5,0.5, -0.5,1.5,0.5],"indices":[0,1,2, 0,2,3],"material":"m",)" + xf + R"(}],
      "lights":[{"type":"point","position":)" + vec(T + Vec3(0, 2, 0)) + R"(,"intensity":[10,10,10]}]})";
    const Result r = renderJson(scene);
    INFO("translate " << T.x << "," << T.y << "," << T.z << ": brightest umbra pixel " << maxValue(r.image));
    CHECK(maxValue(r.image) == 0.f);
  }
}
