// The rasterizer's numerically hard cases at scene level, checked against the path tracer (the same
// camera, materials and radiometry) or against analytic visibility.
#include <catch2/catch.hpp>

#include "tests/stability/StabilityHarness.h"

using namespace lucent;
using namespace lucent::stability;

// near = 1e-3 with far = 1e5 in a standard float depth buffer resolves only ~z^2 / near * 2^-24: at
// z = 1e3 that is 60 units, so two planes 1 unit apart z-fight. Reversed-Z float depth (or a 1/z
// mapping with enough precision) keeps them ordered at every distance.
TEST_CASE("depth_near_far_no_zfight: planes 1e-3 z apart stay ordered with near 1e-3 and far 1e5", "[stability][raster]") {
  for (double z : {1.0, 100.0, 1e4}) {
    const double zb = z * (1.0 + 1e-3), h = z;  // quads much larger than the view
    const std::string scene = std::string(R"({"film":{"width":16,"height":16},
      "camera":{"position":[0,0,0],"look_at":[0,0,-1],"up":[0,1,0],"fov_y":30,"near":0.001,"far":100000},
      "render":{"mode":"raster","spp":1},
      "materials":{"front":{"type":"diffuse","albedo":[0,0,0],"emission":[1,0,0]},
                   "back":{"type":"diffuse","albedo":[0,0,0],"emission":[0,1,0]}},
      "shapes":[{"type":"mesh","positions":[)") + num(-h) + "," + num(-h) + "," + num(-z) + "," + num(h) + "," + num(-h) + "," +
                              num(-z) + "," + num(h) + "," + num(h) + "," + num(-z) + "," + num(-h) + "," + num(h) + "," +
                              num(-z) + R"(],"indices":[0,1,2, 0,2,3],"material":"front"},
                {"type":"mesh","positions":[)" + num(-h) + "," + num(-h) + "," + num(-zb) + "," + num(h) + "," + num(-h) +
                              "," + num(-zb) + "," + num(h) + "," + num(h) + "," + num(-zb) + "," + num(-h) + "," + num(h) +
                              "," + num(-zb) + R"(],"indices":[0,1,2, 0,2,3],"material":"back"}]})";
    const Result r = renderJson(scene);
    int wrong = 0;
    for (int y = 0; y < 16; ++y)
      for (int x = 0; x < 16; ++x) {
        const Color c = r.image.at(x, y);
        if (!(c.x > 0.99f && c.y < 0.01f)) ++wrong;
      }
    INFO("z " << z << ": " << wrong << " pixels not the front plane");
    CHECK(wrong == 0);
  }
}

namespace {
// A floor of +-1e5 (a triangle far larger than any guard band, crossing the near plane and reaching
// behind the eye, where w <= 0) under a point light, seen at a steep angle.
std::string hugeFloor(const char* mode, int spp) {
  return std::string(R"({"film":{"width":32,"height":24},
    "camera":{"position":[0,1,0],"look_at":[0,0.2,-3],"up":[0,1,0],"fov_y":70,"near":0.001,"far":1000000},
    "render":{"mode":")") + mode + R"(","spp":)" + std::to_string(spp) + R"(,"max_depth":1},
    "materials":{"m":{"type":"diffuse","albedo":[0.6,0.6,0.6]}},
    "shapes":[{"type":"mesh","positions":[-1e5,0,-1e5, 1e5,0,-1e5, 1e5,0,1e5, -1e5,0,1e5],"indices":[0,2,1, 0,3,2],"material":"m"}],
    "lights":[{"type":"point","position":[0.5,2,-2],"intensity":[10,10,10]}]})";
}
}  // namespace

// Without homogeneous clipping against the near plane (or with a guard band that overflows fixed
// point), the huge floor comes out inverted, missing or with NaN depth; its radiance must equal the path
// tracer's rho I cos / (pi r^2) at every pixel.
TEST_CASE("clip_huge_behind_camera: a 2e5-wide floor crossing the near plane and w <= 0 matches the path tracer",
          "[stability][raster]") {
  const Result raster = renderJson(hugeFloor("raster", 64));
  const Result path = renderJson(hugeFloor("path", 64));
  REQUIRE(allFinite(raster.image));
  dump(raster.image, "huge_floor_raster");
  dump(path.image, "huge_floor_path");
  int bad = 0, lit = 0;
  for (int y = 0; y < 24; ++y)
    for (int x = 0; x < 32; ++x) {
      const float a = raster.image.at(x, y).x, b = path.image.at(x, y).x;
      if (b > 1e-3f) ++lit;
      if (std::fabs(a - b) > 0.03f * b + 2e-3f) {
        if (bad < 12) UNSCOPED_INFO("pixel " << x << "," << y << ": raster " << a << " path " << b);
        ++bad;
      }
    }
  INFO(lit << " lit pixels, " << bad << " disagree");
  CHECK(bad <= 16);  // the horizon row may differ in coverage, nothing else
  CHECK(lit > 400);
  CHECK(raster.counter(Counters::nan_samples) == 0);
}

// Shadow-map acne and depth precision far from the origin: the raster image of a lit scene translated
// by 1e4 equals the one at the origin (the view and light matrices must be built relative to the eye,
// or their float rounding swamps the depth bias and the floor self-shadows).
TEST_CASE("raster_translated_invariance: shadow maps and depth at 1e4 from the origin", "[stability][raster]") {
  auto scene = [](const Vec3& T) {
    auto P = [&](double x, double y, double z) { return vec(x + T.x, y + T.y, z + T.z); };
    const std::string xf = R"("transform":[{"translate":)" + vec(T) + "}]";
    return std::string(R"({"film":{"width":32,"height":32},
      "camera":{"position":)") + P(0, 2.5, 5) + R"(,"look_at":)" + P(0, 0.5, 0) + R"(,"up":[0,1,0],"fov_y":40,"near":0.01,"far":1000},
      "render":{"mode":"raster","spp":2},
      "materials":{"floor":{"type":"diffuse","albedo":[0.7,0.7,0.7]},"box":{"type":"diffuse","albedo":[0.6,0.3,0.2]}},
      "shapes":[{"type":"mesh","positions":[-3,0,-3, 3,0,-3, 3,0,3, -3,0,3],"indices":[0,2,1, 0,3,2],"material":"floor",)" + xf + R"(},
                {)" + boxMesh(Vec3(-1.25f, 0.f, -0.75f), Vec3(-0.25f, 1.f, 0.25f)) + R"(,"material":"box",)" + xf + R"(}],
      "lights":[{"type":"directional","direction":[0.9,-0.25,-0.3],"irradiance":[3,3,3]},
                {"type":"point","position":)" + P(1.5, 2.5, 1) + R"(,"intensity":[6,6,6]}]})";
  };
  const Result ref = renderJson(scene(Vec3(0.f)));
  for (const Vec3& T : {Vec3(1e4f, 0.f, 1e4f), Vec3(-1e4f, 1e4f, 0.f)}) {
    const Result r = renderJson(scene(T));
    int differ = 0;
    for (std::size_t i = 0; i < ref.image.rgb.size(); ++i)
      if (std::fabs(ref.image.rgb[i] - r.image.rgb[i]) > 0.02f * ref.image.rgb[i] + 2e-3f) ++differ;
    const double frac = double(differ) / double(ref.image.rgb.size());
    INFO("translate " << T.x << "," << T.y << "," << T.z << ": " << frac << " of pixel channels differ");
    CHECK(frac <= 0.03);  // silhouette pixels shift by rounding; acne would darken the lit floor
    CHECK(allFinite(r.image));
  }
}

namespace {
// A checker-textured triangle whose apex is pushed 16x further along its view ray: on screen it is the
// same triangle, but w differs by 16 between its vertices, so affine (screen-space) interpolation of
// the uvs puts the checker in the wrong place. The near plane cuts the long triangle as well.
std::string nonUniformW(const char* mode) {
  const Vec3 eye(0, 0, 0);
  const Vec3 a(-1, -1, -2), b(1, -1, -2), c = eye + 16.f * (Vec3(0, 1, -2) - eye);
  return std::string(R"({"film":{"width":32,"height":32},
    "camera":{"position":[0,0,0],"look_at":[0,0,-1],"up":[0,1,0],"fov_y":70,"near":0.01,"far":1000},
    "render":{"mode":")") + mode + R"(","spp":16,"max_depth":1},
    "materials":{"m":{"type":"diffuse","albedo":{"checker":{"scale":4,"a":[0.1,0.1,0.1],"b":[0.9,0.9,0.9]},"filter":"nearest"}}},
    "shapes":[{"type":"mesh","positions":[)" + num(a.x) + "," + num(a.y) + "," + num(a.z) + "," + num(b.x) + "," + num(b.y) + "," +
         num(b.z) + "," + num(c.x) + "," + num(c.y) + "," + num(c.z) + R"(],"indices":[0,1,2],"uvs":[0,0, 1,0, 0.5,1],"material":"m"}],
    "lights":[{"type":"directional","direction":[0,0,-1],"irradiance":[3.14159265,3.14159265,3.14159265]}]})";
}
}  // namespace

// dEQP poly_attrib_clip at scene level: without perspective-correct attribute interpolation (or with
// clipping that interpolates attributes linearly in screen space), the raster checker departs from the
// ray-traced one over most of the triangle; with it they differ only on checker edges (sampling).
TEST_CASE("clip_attr_nonuniform_w: a checker on a triangle with w ratio 16 matches the path tracer", "[stability][raster]") {
  const Result raster = renderJson(nonUniformW("raster"));
  const Result path = renderJson(nonUniformW("path"));
  dump(raster.image, "nonuniform_w_raster");
  dump(path.image, "nonuniform_w_path");
  int covered = 0, bad = 0;
  for (int y = 0; y < 32; ++y)
    for (int x = 0; x < 32; ++x) {
      const float a = raster.image.at(x, y).x, b = path.image.at(x, y).x;
      if (b > 0.f || a > 0.f) ++covered;
      if (std::fabs(a - b) > 0.1f) ++bad;  // a checker cell flip changes the value by ~0.8
    }
  INFO(covered << " covered pixels, " << bad << " differ by more than 0.1");
  CHECK(covered > 200);
  CHECK(bad <= covered / 10);  // checker edges and the silhouette only
  CHECK(allFinite(raster.image));
}
