// Degenerate and garbage input, non-finite samples, and the numerical-health counters of every job.
#include <catch2/catch.hpp>

#include <filesystem>
#include <random>

#include "renderer/trace/TraceScene.h"
#include "tests/stability/StabilityHarness.h"

using namespace lucent;
using namespace lucent::stability;

namespace {

// A lit floor quad plus, in the same mesh, `bad` extra triangles that are degenerate. The good part is
// identical in both versions, so the images must agree exactly where the degenerates would be.
std::string degenerateScene(const char* mode, bool withDegenerates) {
  // Vertices 0-3: the floor. 4-6: collinear. 7: a duplicate of 4. 8-10: pbrt's BadCases sliver
  // (Triangle.BadCases: a needle whose float cross product underflows).
  const std::string positions =
      "[-2,0,-2, 2,0,-2, 2,0,2, -2,0,2,"
      " 0,0.5,0, 1,1,1, 2,1.5,2,"
      " 0,0.5,0,"
      " -0.5,0.25,0.5, -0.5,0.25,0.50000001, -0.49999999,0.25,0.5]";
  std::string indices = "[0,2,1, 0,3,2";
  if (withDegenerates)
    indices += ", 4,5,6"    // collinear
               ", 4,7,5"    // zero area through a repeated position
               ", 0,0,1"    // repeated index
               ", 1,1,1"    // one vertex three times
               ", 8,9,10";  // sliver below float resolution
  indices += "]";
  return std::string(R"({"film":{"width":24,"height":24},
    "camera":{"position":[0,3,3],"look_at":[0,0,0],"up":[0,1,0],"fov_y":50},
    "render":{"mode":")") + mode + R"(","spp":4,"max_depth":3},
    "materials":{"m":{"type":"diffuse","albedo":[0.7,0.7,0.7]}},
    "shapes":[{"type":"mesh","positions":)" + positions + R"(,"indices":)" + indices + R"(,"material":"m"}],
    "lights":[{"type":"point","position":[0.5,2,0.5],"intensity":[8,8,8]}]})";
}

}  // namespace

// Without validation at BVH build / triangle setup, a zero-area triangle gives a NaN normal (0/0) that
// propagates into every pixel that hits it or receives light via it.
void checkDegenerateScene(const char* mode) {
  const Result bad = renderJson(degenerateScene(mode, true));
  const Result good = renderJson(degenerateScene(mode, false));
  INFO(mode << ": degenerate_primitives " << bad.counter(Counters::degenerate_primitives));
  CHECK(bad.counter(Counters::degenerate_primitives) == 5);
  CHECK(good.counter(Counters::degenerate_primitives) == 0);
  CHECK(bad.counter(Counters::nan_samples) == 0);
  CHECK(allFinite(bad.image));
  CHECK(bad.image.rgb == good.image.rgb);  // the degenerates contribute nothing, not even a different BVH hit
}

TEST_CASE("degenerate_geometry_ok: zero-area, collinear, repeated-index and sliver triangles are accepted, skipped, counted",
          "[stability][degenerate]") {
  for (const char* mode : {"path", "whitted", "raster"}) checkDegenerateScene(mode);
}

// Without the build-time filter in Rasterizer::Impl::buildGeometry (the TraceScene definition, shared
// in geometry/Degenerate.h) the job reports 0 for zero-area triangles (they make no fragments) and a
// spp-dependent number for the others, counted per fragment quad in every pass.
TEST_CASE("degenerate_geometry_raster_count: the raster mode counts each degenerate primitive once",
          "[stability][degenerate][raster]") {
  const Result bad = renderJson(degenerateScene("raster", true));
  CHECK(bad.counter(Counters::degenerate_primitives) == 5);
  CHECK(bad.report.passes.size() > 1);  // several passes, still counted once
}

// The parser's side of degenerate input. Rejected with 422 at the value's pointer: what the renderer
// cannot make finite (a negative radius; non-finite numbers are not JSON or overflow, see parse tests).
// Accepted: a zero radius (skipped at build, counted) and zero-length vertex normals (the triangle is
// rendered with its geometric normal). Without the fix the parser rejects both with 422; without the
// skip a zero radius divides by zero ((p - c) / r) and a zero normal, or its transform, normalizes to NaN.
namespace {
// The floor of degenerateScene, a small lit triangle above it (rotated, so its normals go through the
// transform) and, with `degenerate`, zero normals on that triangle and two zero-radius spheres (one
// scaled by a transform).
std::string acceptedScene(const char* mode, bool degenerate) {
  std::string shapes = R"({"type":"mesh","positions":[-2,0,-2, 2,0,-2, 2,0,2, -2,0,2],"indices":[0,2,1, 0,3,2],
      "material":"m"},
    {"type":"mesh","positions":[-0.5,0.5,-0.5, 0.5,0.5,-0.5, 0,0.5,0.5],"indices":[0,2,1],
      "transform":[{"rotate":{"axis":[0,1,0],"degrees":30}}],)";
  // Tilted normals: were the zero one merely skipped in the interpolation, the other two would show.
  if (degenerate) shapes += R"("normals":[0.5,1,0, 0,0,0, 0,1,0.5],)";
  shapes += R"("material":"m"})";
  if (degenerate)
    shapes += R"(, {"type":"sphere","center":[0,1,0],"radius":0,"material":"m"},
      {"type":"sphere","center":[1,1,0],"radius":0.0,"material":"m","transform":[{"scale":[2,2,2]}]})";
  return std::string(R"({"film":{"width":24,"height":24},
    "camera":{"position":[0,3,3],"look_at":[0,0,0],"up":[0,1,0],"fov_y":50},
    "render":{"mode":")") + mode + R"(","spp":4,"max_depth":3},
    "materials":{"m":{"type":"diffuse","albedo":[0.7,0.7,0.7]}},
    "shapes":[)" + shapes + R"(],
    "lights":[{"type":"point","position":[0.5,2,0.5],"intensity":[8,8,8]}]})";
}
}  // namespace

TEST_CASE("degenerate_input_errors: negative radius is 422 at its pointer - zero radius and zero normals are accepted, "
          "skipped, counted",
          "[stability][degenerate]") {
  const std::string head = R"({"materials":{"m":{"type":"diffuse"}},"shapes":[)";
  auto pointerOf = [&](const std::string& shape) -> std::string {
    try {
      parse(head + shape + "]}");
    } catch (const SceneError& e) {
      CHECK(e.kind() == SceneError::Kind::Invalid);  // 422
      return e.pointer();
    }
    return "(accepted)";
  };
  CHECK(pointerOf(R"({"type":"sphere","center":[0,0,0],"radius":-1,"material":"m"})") == "/shapes/0/radius");
  CHECK(pointerOf(R"({"type":"sphere","center":[0,0,0],"radius":-1e-30,"material":"m"})") == "/shapes/0/radius");
  CHECK(pointerOf(R"({"type":"sphere","center":[0,0,0],"radius":0,"material":"m"})") == "(accepted)");
  CHECK(pointerOf(R"({"type":"mesh","positions":[0,0,0,1,0,0,0,1,0],"indices":[0,1,2],"normals":[0,0,1, 0,0,0, 0,0,1],"material":"m"})") ==
        "(accepted)");
  {
    const SceneDesc d = parse(acceptedScene("path", true));
    REQUIRE(d.shapes.size() == 4);
    CHECK(d.shapes[1].mesh.normals[1] == Vec3(0.f));  // kept zero through the transform, not 0/0
    CHECK(isFinite(d.shapes[1].mesh.normals[0]));
    CHECK(d.shapes[2].radius == 0.f);
    CHECK(d.shapes[3].radius == 0.f);
  }
  for (const char* mode : {"path", "whitted", "raster"}) {
    const Result bad = renderJson(acceptedScene(mode, true));
    const Result good = renderJson(acceptedScene(mode, false));
    INFO(mode << ": degenerate_primitives " << bad.counter(Counters::degenerate_primitives) << ", nan "
              << bad.counter(Counters::nan_samples));
    CHECK(bad.counter(Counters::degenerate_primitives) == 2);  // the two spheres; the triangle is kept
    CHECK(good.counter(Counters::degenerate_primitives) == 0);
    CHECK(bad.counter(Counters::nan_samples) == 0);
    CHECK(allFinite(bad.image));
    CHECK(maxValue(bad.image) > 0.f);
    // The spheres add nothing, and the zero normal makes its triangle shade with the geometric
    // normal: exactly the image of the same triangle without normals.
    CHECK(bad.image.rgb == good.image.rgb);
  }
}

// Scenes built in code or by importers can carry what JSON cannot: NaN, Inf and 1e30 vertices, NaN
// normals, zero-radius and NaN spheres. Without the build-time filter Embree computes NaN bounds (a
// corrupt BVH) and the kernels divide by zero radii.
namespace {
Result renderNonFinite(RenderMode mode) {
  const float nan = std::numeric_limits<float>::quiet_NaN();
  {
    SceneDesc d = parse(degenerateScene(mode == RenderMode::Raster ? "raster" : "path", false));
    d.render.mode = mode;
    ShapeDesc bad;
    bad.material = 0;
    bad.mesh.positions = {{0, 1, 0}, {1, 1, 0}, {0, 1, 1}, {nan, 0, 0}, {kInfinity, 0, 0}, {1e30f, 0, 0}, {0, 1, 0.5f}};
    bad.mesh.normals = {{0, 1, 0}, {nan, nan, nan}, {0, 0, 0}, {0, 1, 0}, {0, 1, 0}, {0, 1, 0}, {0, 1, 0}};
    bad.mesh.indices = {3, 0, 1, 0, 4, 1, 0, 1, 5};  // one NaN, one Inf, one 1e30 vertex
    d.shapes.push_back(bad);
    ShapeDesc zero;
    zero.type = ShapeType::Sphere;
    zero.center = {0, 0.5f, 0};
    zero.radius = 0.f;
    d.shapes.push_back(zero);
    ShapeDesc nanSphere = zero;
    nanSphere.center = {nan, 0, 0};
    nanSphere.radius = 1.f;
    d.shapes.push_back(nanSphere);
    // A valid triangle whose vertex normals are NaN and zero: shading must fall back to the geometric
    // normal instead of producing NaN.
    ShapeDesc badNormals;
    badNormals.material = 0;
    badNormals.mesh.positions = {{-0.5f, 0.5f, -0.5f}, {0.5f, 0.5f, -0.5f}, {0.f, 0.5f, 0.5f}};
    badNormals.mesh.normals = {{nan, nan, nan}, {0, 0, 0}, {0, 1, 0}};
    badNormals.mesh.indices = {0, 2, 1};
    d.shapes.push_back(badNormals);
    return renderDesc(d);
  }
}
}  // namespace

TEST_CASE("degenerate_nonfinite_ok: NaN / Inf / 1e30 vertices, NaN normals, zero-radius spheres", "[stability][degenerate]") {
  for (RenderMode mode : {RenderMode::Path, RenderMode::Whitted, RenderMode::Raster}) {
    const Result r = renderNonFinite(mode);
    INFO("mode " << int(mode) << ": degenerate_primitives " << r.counter(Counters::degenerate_primitives) << ", nan "
                 << r.counter(Counters::nan_samples));
    CHECK(r.counter(Counters::degenerate_primitives) == 5);  // 3 triangles + 2 spheres
    CHECK(r.counter(Counters::nan_samples) == 0);
    CHECK(allFinite(r.image));
    CHECK(maxValue(r.image) > 0.f);
  }
}

// Without the build-time filter the raster job counts the NaN/Inf triangles per fragment quad and pass
// (or not at all once clipped away) and tessellates the NaN-centre sphere into NaN vertices.
TEST_CASE("degenerate_nonfinite_raster_count: the raster mode counts NaN/Inf/1e30 triangles and bad spheres once",
          "[stability][degenerate][raster]") {
  const Result r = renderNonFinite(RenderMode::Raster);
  CHECK(r.counter(Counters::degenerate_primitives) == 5);
}

// Embree's GarbageGeometryTest: random buffers must never crash the build or the traversal. Without the
// index/finiteness filter an out-of-range index reads out of bounds (ASan) and NaN vertices corrupt
// the BVH.
TEST_CASE("garbage_mesh_commit: 1000 random meshes of up to 256 triangles build and trace", "[stability][degenerate]") {
  std::mt19937 rng(2024);
  const float specials[] = {0.f, -0.f, 1e-38f, 1e-45f, 1e30f, -1e30f, kInfinity, -kInfinity,
                            std::numeric_limits<float>::quiet_NaN(), 1.f, -1.f, 3.4e38f};
  std::uint64_t badHits = 0, hits = 0;
  for (int seed = 0; seed < 1000; ++seed) {
    SceneDesc d;
    d.materials.push_back({});
    ShapeDesc s;
    const int nv = 1 + int(rng() % 64), nt = int(rng() % 257);
    for (int i = 0; i < nv; ++i) {
      Vec3 p;
      for (int k = 0; k < 3; ++k) {
        const unsigned kind = rng() % 8;
        p[k] = kind == 0 ? specials[rng() % std::size(specials)]
                         : std::uniform_real_distribution<float>(-2.f, 2.f)(rng) * (kind == 1 ? 1e6f : 1.f);
      }
      s.mesh.positions.push_back(p);
    }
    for (int i = 0; i < 3 * nt; ++i) s.mesh.indices.push_back(rng() % 16 == 0 ? std::uint32_t(rng()) : std::uint32_t(rng() % nv));
    d.shapes.push_back(std::move(s));
    const TraceScene scene(d);
    for (int k = 0; k < 16; ++k) {
      Ray r;
      r.o = {0, 0, 5};
      r.d = glm::normalize(Vec3(std::uniform_real_distribution<float>(-0.5f, 0.5f)(rng),
                                std::uniform_real_distribution<float>(-0.5f, 0.5f)(rng), -1.f));
      if (const std::optional<Hit> h = scene.intersect(r)) {
        ++hits;
        if (!isFinite(h->p) || !isFinite(h->ng) || !std::isfinite(h->t) || h->prim < 0 ||
            std::size_t(h->prim) >= d.shapes[0].mesh.triangleCount())
          ++badHits;
      }
    }
  }
  INFO(hits << " hits");
  CHECK(hits > 0);
  CHECK(badHits == 0);
}

// pbrt's guard: a non-finite sample is dropped and counted, never averaged into the pixel. Fault
// injection through a NaN / Inf emitter (only possible in code: the parser rejects it) covering exactly
// the left half of an orthographic view; without the guard those pixels are NaN, and a NaN in the film
// sums poisons the job's error estimate.
TEST_CASE("nan_sample_guard: NaN and Inf radiance samples are dropped and counted exactly", "[stability][nan]") {
  for (float bad : {std::numeric_limits<float>::quiet_NaN(), kInfinity}) {
    SceneDesc d;
    d.film = {16, 8};
    d.camera.type = CameraType::Orthographic;
    d.camera.position = {0, 0, 5};
    d.camera.look_at = {0, 0, 0};
    d.camera.height = 2.f;  // view [-2, 2] x [-1, 1]
    d.render.spp = 8;
    d.render.max_depth = 2;
    d.render.threads = 2;
    MaterialDesc m;
    m.albedo.value = Color(0.f);
    m.emission = Color(bad, 1.f, 1.f);
    d.materials.push_back(m);
    ShapeDesc q;
    q.material = 0;
    // Covers x in [-3, 0]: exactly the left 8 columns (pixel edges at x = 0).
    q.mesh.positions = {{-3, -2, 0}, {0, -2, 0}, {0, 2, 0}, {-3, 2, 0}};
    q.mesh.indices = {0, 1, 2, 0, 2, 3};
    d.shapes.push_back(q);
    for (RenderMode mode : {RenderMode::Path, RenderMode::Raster}) {
      d.render.mode = mode;
      const Result r = renderDesc(d);
      const std::uint64_t injected = std::uint64_t(d.render.spp) * 8 * 8;  // spp x left-half pixels
      INFO("bad " << bad << " mode " << int(mode) << ": nan_samples " << r.counter(Counters::nan_samples));
      CHECK(r.counter(Counters::nan_samples) == injected);
      CHECK(allFinite(r.image));
      CHECK(std::isfinite(r.film.errorEstimate()));
      for (const PassReport& p : r.report.passes) CHECK(!std::isnan(p.error));
    }
  }
}

// The numerical-health report is all zeros on every shipped example: no degenerate primitive, no NaN
// sample, no ray that escaped a closed mesh. A kernel that counts every environment miss as an
// "escape" makes the counter useless as a leak detector.
TEST_CASE("example_scenes_healthy: degenerate_primitives, nan_samples, escaped_rays are 0 on scenes/*.json",
          "[stability][counters]") {
  int scenes = 0;
  for (const auto& entry : std::filesystem::directory_iterator(LUCENT_SCENES_DIR)) {
    if (entry.path().extension() != ".json") continue;
    SceneDesc d = loadSceneFile(entry.path());
    const double aspect = double(d.film.width) / d.film.height;
    d.film.height = 32;
    d.film.width = std::max(1, int(32 * aspect));
    d.render.spp = 2;
    d.render.seconds.reset();
    d.render.target_error.reset();
    const Result r = renderDesc(d);
    ++scenes;
    INFO(entry.path().filename().string() << ": degenerate " << r.counter(Counters::degenerate_primitives) << ", nan "
                                          << r.counter(Counters::nan_samples) << ", escaped "
                                          << r.counter(Counters::escaped_rays));
    CHECK(r.counter(Counters::degenerate_primitives) == 0);
    CHECK(r.counter(Counters::nan_samples) == 0);
    CHECK(r.counter(Counters::escaped_rays) == 0);
    CHECK(allFinite(r.image));
  }
  CHECK(scenes >= 5);
}

// Gouraud lights vertices. A vertex without a normal (none given, or a zero one) used to be lit as if it
// faced the viewer, so a floor seen at a grazing angle under a light straight above came out lit by
// dot(view, light) instead of dot(up, light): the image differed from the same floor with its normals
// given. Now such triangles get their geometric normal at their own vertices, as in every other mode.
TEST_CASE("gouraud_missing_normals: triangles without vertex normals shade with their geometric normal",
          "[stability][degenerate][raster]") {
  auto floor = [](const std::string& normals) {
    return std::string(R"({"film":{"width":32,"height":24},
      "camera":{"position":[0,0.6,4],"look_at":[0,0,0],"up":[0,1,0],"fov_y":50},
      "render":{"mode":"raster","spp":1,"shading":"gouraud"},
      "materials":{"m":{"type":"diffuse","albedo":[0.7,0.7,0.7]}},
      "shapes":[{"type":"mesh","positions":[-3,0,-3, 3,0,-3, 3,0,3, -3,0,3],"indices":[0,2,1, 0,3,2])") +
           normals + R"(,"material":"m"}],
      "lights":[{"type":"point","position":[0,3,0],"intensity":[20,20,20]}]})";
  };
  const Result given = renderJson(floor(R"(,"normals":[0,1,0, 0,1,0, 0,1,0, 0,1,0])"));
  const Result none = renderJson(floor(""));
  const Result zero = renderJson(floor(R"(,"normals":[0,1,0, 0,0,0, 0,1,0, 0,1,0])"));
  REQUIRE(maxValue(given.image) > 0.f);
  CHECK(none.image.rgb == given.image.rgb);
  CHECK(zero.image.rgb == given.image.rgb);
  CHECK(allFinite(zero.image));
}
