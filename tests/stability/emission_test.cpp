// One-sided area emission (CONTRACT §2): light leaves the front of an emitter only (the counter-clockwise
// normal of a mesh, the outside of a sphere) unless its material is "two_sided", in every mode, seen
// directly, by light sampling and in the MIS weights. Each scene goes through the parser and the render
// facade. A kernel that emits from both sides makes the back-side halves below bright.
#include <unistd.h>

#include <catch2/catch.hpp>
#include <fstream>

#include "tests/stability/StabilityHarness.h"

using namespace lucent;
using namespace lucent::stability;

namespace {

const char* modeName(RenderMode m) {
  return m == RenderMode::Path ? "path" : m == RenderMode::Whitted ? "whitted" : "raster";
}

std::string lampMaterial(double Le, bool twoSided) {
  return std::string(R"({"type":"diffuse","albedo":[0,0,0],"emission":)") + vec(Le, Le, Le) +
         (twoSided ? R"(,"two_sided":true})" : "}");
}

// A vertical 0.5 x 0.5 lamp in the plane x = 0 whose counter-clockwise normal is +x, over a diffuse floor
// (rho 0.5), seen straight from above (orthographic, x in [-2, 2], z in [-1, 1]; the lamp is edge-on,
// so no pixel sees it). The floor at x > 0 faces the lamp's front, at x < 0 its back. `extra` adds shapes.
std::string lampOverFloor(RenderMode mode, bool twoSided, int spp, int maxDepth = 1, const char* strategy = "mis",
                          const std::string& extra = "") {
  return std::string(R"({"film":{"width":32,"height":16},
    "camera":{"type":"orthographic","position":[0,5,0],"look_at":[0,0,0],"up":[0,0,-1],"height":2},
    "render":{"mode":")") + modeName(mode) + R"(","spp":)" + std::to_string(spp) + R"(,"max_depth":)" +
         std::to_string(maxDepth) + R"(,"light_sampling":")" + strategy + R"("},
    "materials":{"floor":{"type":"diffuse","albedo":[0.5,0.5,0.5]},"lamp":)" + lampMaterial(4.0, twoSided) + R"(},
    "shapes":[{"type":"mesh","positions":[-3,0,-2, 3,0,-2, 3,0,2, -3,0,2],"indices":[0,2,1, 0,3,2],"material":"floor"},
              {"type":"mesh","positions":[0,0.2,-0.25, 0,0.2,0.25, 0,0.7,0.25, 0,0.7,-0.25],"indices":[0,2,1, 0,3,2],
               "material":"lamp"})" + extra + "]}";
}

// Mean and standard error of channel 0 over the columns [x0, x1).
Estimate columns(const Film& f, int x0, int x1) {
  double s = 0, v = 0;
  const double N = double(x1 - x0) * f.height();
  for (int y = 0; y < f.height(); ++y)
    for (int x = x0; x < x1; ++x) {
      s += pixelMean(f.pixel(x, y), 0);
      v += varOfMean(f.pixel(x, y), 0);
    }
  return {s / N, std::sqrt(v) / N};
}

int sppFor(RenderMode m) { return m == RenderMode::Raster ? 4 : 64; }

}  // namespace

TEST_CASE("emission_one_sided_mesh: a lamp lights the floor in front of it only, in every mode",
          "[stability][emission]") {
  double front[3] = {0, 0, 0};
  int k = 0;
  for (RenderMode mode : {RenderMode::Path, RenderMode::Whitted, RenderMode::Raster}) {
    const Result r = renderJson(lampOverFloor(mode, false, sppFor(mode)));
    const Estimate back = columns(r.film, 0, 16), lit = columns(r.film, 16, 32);
    INFO(modeName(mode) << ": back half " << back.mean << ", front half " << lit.mean << " +- " << lit.sigma);
    CHECK(back.mean == 0.0);  // the floor behind the lamp sees only its back
    CHECK(lit.mean > 0.02);
    CHECK(r.counter(Counters::nan_samples) == 0);
    front[k++] = lit.mean;
    // Two-sided: the back half is lit as the front half (the scene is symmetric about x = 0), and the
    // front half is what the one-sided lamp gave it.
    const Result both = renderJson(lampOverFloor(mode, true, sppFor(mode)));
    const Estimate b0 = columns(both.film, 0, 16), b1 = columns(both.film, 16, 32);
    INFO("two-sided: back half " << b0.mean << " +- " << b0.sigma << ", front half " << b1.mean);
    CHECK(b0.mean == Approx(b1.mean).epsilon(0.03));
    CHECK(b1.mean == Approx(lit.mean).epsilon(0.03));
  }
  // The three modes agree on the lit half (the rasterizer's polygon irradiance is exact).
  CHECK(front[1] == Approx(front[0]).epsilon(0.03));
  CHECK(front[2] == Approx(front[0]).epsilon(0.03));
}

TEST_CASE("emission_one_sided_seen_directly: the front of a quad shows Le, its back nothing, unless two_sided",
          "[stability][emission]") {
  for (RenderMode mode : {RenderMode::Path, RenderMode::Whitted, RenderMode::Raster}) {
    for (bool twoSided : {false, true}) {
      for (double side : {3.0, -3.0}) {
        // The lamp of lampOverFloor fills the view: from x = +3 its front, from x = -3 its back.
        std::string scene = lampOverFloor(mode, twoSided, sppFor(mode));
        const std::string cam = R"("camera":{"type":"orthographic","position":[0,5,0],"look_at":[0,0,0],"up":[0,0,-1],"height":2})";
        scene.replace(scene.find(cam), cam.size(),
                      std::string(R"("camera":{"type":"orthographic","position":)") + vec(side, 0.45, 0.0) +
                          R"(,"look_at":[0,0.45,0],"up":[0,1,0],"height":0.2})");
        const Result r = renderJson(scene);
        const Estimate e = imageMean(r.film);
        const double expected = (side > 0 || twoSided) ? 4.0 : 0.0;
        INFO(modeName(mode) << (twoSided ? " two-sided" : " one-sided") << " seen from x = " << side << ": mean "
                            << e.mean);
        CHECK(e.mean == Approx(expected).margin(1e-5));
      }
    }
  }
}

TEST_CASE("emission_one_sided_sphere: an emissive sphere shows and sends light outward only, unless two_sided",
          "[stability][emission]") {
  for (RenderMode mode : {RenderMode::Path, RenderMode::Whitted, RenderMode::Raster}) {
    for (bool twoSided : {false, true}) {
      // The camera inside the sphere sees its inner side: black when one-sided, Le when two-sided. A
      // diffuse ball inside is lit (by light sampling and by BSDF hits) only by a two-sided sphere.
      const std::string inside = std::string(R"({"film":{"width":16,"height":16},
        "camera":{"position":[0,0,0.5],"look_at":[0,0,-1],"up":[0,1,0],"fov_y":60},
        "render":{"mode":")") + modeName(mode) + R"(","spp":)" + std::to_string(sppFor(mode)) + R"(,"max_depth":4},
        "materials":{"lamp":)" + lampMaterial(1.0, twoSided) + R"(,"ball":{"type":"diffuse","albedo":[0.5,0.5,0.5]}},
        "shapes":[{"type":"sphere","center":[0,0,0],"radius":2,"material":"lamp"},
                  {"type":"sphere","center":[0,0,-0.5],"radius":0.4,"material":"ball"}]})";
      const Result r = renderJson(inside);
      const Estimate e = imageMean(r.film);
      INFO(modeName(mode) << (twoSided ? " two-sided" : " one-sided") << " inside: mean " << e.mean);
      if (twoSided) {
        CHECK(e.mean > 0.4);
      } else {
        CHECK(e.mean == 0.0);
      }
      // Seen from outside, the front: Le at the centre pixel.
      const std::string outside = std::string(R"({"film":{"width":8,"height":8},
        "camera":{"type":"orthographic","position":[0,0,5],"look_at":[0,0,0],"up":[0,1,0],"height":0.5},
        "render":{"mode":")") + modeName(mode) + R"(","spp":)" + std::to_string(sppFor(mode)) + R"(,"max_depth":1},
        "materials":{"lamp":)" + lampMaterial(1.0, twoSided) + R"(},
        "shapes":[{"type":"sphere","center":[0,0,0],"radius":1,"material":"lamp"}]})";
      const Result o = renderJson(outside);
      CHECK(imageMean(o.film).mean == Approx(1.0).epsilon(1e-4));
    }
  }
}

// MIS with one-sided emitters: the light pdf that weights a BSDF hit on a front face must be the density
// with which light sampling produces that direction (which also spends samples on back faces, and gives
// them nothing). Light-only, BSDF-only and MIS then have the same mean; a light sampler and an emitted()
// that disagree about the sides, or an MIS weight from another density, separate them. The scene adds a
// one-sided emissive cube (faces towards and away from every floor point) and 3 bounces.
TEST_CASE("emission_one_sided_mis: light-only, BSDF-only and MIS agree with one-sided emitters",
          "[stability][emission][mis]") {
  const std::string cube = ",{" + boxMesh(Vec3(0.8f, 0.3f, -0.6f), Vec3(1.1f, 0.6f, -0.3f)) + R"(,"material":"lamp"})";
  Result r[3];
  const char* names[3] = {"mis", "light", "bsdf"};
  for (int k = 0; k < 3; ++k) {
    r[k] = renderJson(lampOverFloor(RenderMode::Path, false, k == 2 ? 1024 : 256, 3, names[k], cube));
    const Estimate back = columns(r[k].film, 0, 16);
    INFO(names[k] << ": back half " << back.mean << " +- " << back.sigma);
    // Behind the quad lamp only the cube's light arrives (the quad's back is black): small, not zero.
    CHECK(back.mean < 0.5 * columns(r[k].film, 16, 32).mean);
    CHECK(r[k].counter(Counters::nan_samples) == 0);
  }
  for (int k = 1; k < 3; ++k) {
    const Estimate a = imageMean(r[0].film), b = imageMean(r[k].film);
    const double z = (a.mean - b.mean) / std::sqrt(a.sigma * a.sigma + b.sigma * b.sigma);
    INFO("mis " << a.mean << " +- " << a.sigma << " vs " << names[k] << " " << b.mean << " +- " << b.sigma << ": z " << z);
    CHECK(std::fabs(z) < 4.0);
    CHECK(b.sigma < 0.01 * a.mean);  // power: well below the 2 % the wrong side would change
    for (int half = 0; half < 2; ++half) {
      const Estimate ha = columns(r[0].film, 16 * half, 16 * half + 16), hb = columns(r[k].film, 16 * half, 16 * half + 16);
      const double zh = (ha.mean - hb.mean) / std::sqrt(ha.sigma * ha.sigma + hb.sigma * hb.sigma + 1e-12);
      INFO("half " << half << ": " << ha.mean << " vs " << hb.mean << ", z " << zh);
      CHECK(std::fabs(zh) < 4.0);
    }
  }
}

// glTF emissive materials are one-sided too, by the file's own winding (CONTRACT §2): a triangle
// (0,0,0), (1,0,0), (0,1,0) (counter-clockwise normal +z) under a node at z = -2 shows its emission to a
// camera on the +z side and nothing to one behind it.
TEST_CASE("emission_one_sided_gltf: an emissive glTF triangle emits along its winding normal only",
          "[stability][emission][gltf]") {
  const std::filesystem::path file =
      std::filesystem::temp_directory_path() / ("lucent_emission_tri_" + std::to_string(::getpid()) + ".gltf");
  {
    std::ofstream out(file);
    out << R"({"asset": {"version": "2.0"}, "scene": 0, "scenes": [{"nodes": [0]}],
      "nodes": [{"mesh": 0, "translation": [0, 0, -2]}],
      "meshes": [{"primitives": [{"attributes": {"POSITION": 0}, "indices": 1, "material": 0}]}],
      "materials": [{"pbrMetallicRoughness": {"baseColorFactor": [0, 0, 0, 1], "metallicFactor": 0},
                     "emissiveFactor": [1, 0.5, 0.25]}],
      "buffers": [{"byteLength": 44, "uri": "data:application/octet-stream;base64,AAAAAAAAAAAAAAAAAACAPwAAAAAAAAAAAAAAAAAAgD8AAAAAAAABAAIAAAA="}],
      "bufferViews": [{"buffer": 0, "byteOffset": 0, "byteLength": 36}, {"buffer": 0, "byteOffset": 36, "byteLength": 6}],
      "accessors": [{"bufferView": 0, "componentType": 5126, "count": 3, "type": "VEC3", "min": [0,0,0], "max": [1,1,0]},
                    {"bufferView": 1, "componentType": 5123, "count": 3, "type": "SCALAR"}]})";
  }
  for (RenderMode mode : {RenderMode::Path, RenderMode::Whitted, RenderMode::Raster}) {
    for (double z : {0.0, -4.0}) {
      const std::string scene = std::string(R"({"film":{"width":8,"height":8},
        "camera":{"position":)") + vec(0.25, 0.25, z) + R"(,"look_at":[0.25,0.25,-2],"up":[0,1,0],"fov_y":5},
        "render":{"mode":")" + modeName(mode) + R"(","spp":4,"max_depth":2},
        "shapes":[{"type":"gltf","file":")" + file.filename().string() + R"("}]})";
      const SceneDesc d = parse(scene);
      REQUIRE(d.materials.size() == 1);
      CHECK_FALSE(d.materials[0].two_sided);
      const Result r = renderDesc(d);
      const Estimate e = imageMean(r.film, 0);
      INFO(modeName(mode) << " from z = " << z << ": mean " << e.mean);
      CHECK(e.mean == Approx(z > -2 ? 1.0 : 0.0).margin(1e-5));
    }
  }
  std::filesystem::remove(file);
}
