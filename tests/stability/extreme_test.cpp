// Extreme materials, grazing angles, tiny bright lights, degenerate cameras, long accumulations and
// tangent frames near the poles, end to end.
#include <catch2/catch.hpp>

#include <glm/gtc/matrix_transform.hpp>

#include "tests/stability/StabilityHarness.h"

using namespace lucent;
using namespace lucent::stability;

namespace {

// A white furnace: a non-reflecting enclosure (sphere r = 10, two-sided: the camera sees its inside)
// emitting Le = 1 around `object` at the origin, camera outside the object looking at it. A lossless object (albedo-1 diffuse, mirror, any
// dielectric, smooth albedo-1 conductor) is invisible: every pixel is 1.
std::string materialFurnace(const std::string& material, const std::string& shape, int spp = 32) {
  return std::string(R"({"film":{"width":16,"height":16},
    "camera":{"position":[0,0.5,4],"look_at":[0,0,0],"up":[0,1,0],"fov_y":30},
    "render":{"spp":)") + std::to_string(spp) + R"(,"max_depth":256},
    "materials":{"wall":{"type":"diffuse","albedo":[0,0,0],"emission":[1,1,1],"two_sided":true},"obj":)" + material + R"(},
    "shapes":[{"type":"sphere","center":[0,0,0],"radius":10,"material":"wall"},)" + shape + "]}";
}
const std::string kSphere = R"({"type":"sphere","center":[0,0,0],"radius":1,"material":"obj"})";
const std::string kCube = "{" + boxMesh(Vec3(-0.75f), Vec3(0.75f)) +
                          R"(,"material":"obj","transform":[{"rotate":{"axis":[1,1,0],"degrees":30}}]})";

}  // namespace

// Each extreme material without its fix: a dielectric that loses the TIR branch (ior 2.4 cube) or
// mishandles ior 1.0 (0/0 in Fresnel) darkens or NaNs; a GGX at roughness 0 divides by alpha = 0; a
// Blinn-Phong lobe of exponent 1e5 overflows (n.h)^p * (p + 8) or its sampling pdf; an albedo-1 diffuse
// with a biased roulette is not exactly Le.
TEST_CASE("furnace_extreme_materials: lossless materials vanish in a white furnace, lossy ones never gain",
          "[stability][materials]") {
  struct Case {
    const char* name;
    std::string material, shape;
    double lo, hi;  // bounds of the image mean (lossless: exactly 1 up to noise)
  };
  const std::vector<Case> cases = {
      {"diffuse albedo 1", R"({"type":"diffuse","albedo":[1,1,1]})", kSphere, 1, 1},
      {"mirror albedo 1", R"({"type":"mirror","albedo":[1,1,1]})", kCube, 1, 1},
      {"dielectric ior 1.0", R"({"type":"dielectric","ior":1.0})", kCube, 1, 1},
      {"dielectric ior 1.5", R"({"type":"dielectric","ior":1.5})", kSphere, 1, 1},
      {"dielectric ior 2.4 cube (TIR)", R"({"type":"dielectric","ior":2.4})", kCube, 1, 1},
      {"GGX roughness 0 metal", R"({"type":"microfacet","albedo":[1,1,1],"roughness":0,"metallic":1})", kSphere, 1, 1},
      {"GGX roughness 1 metal", R"({"type":"microfacet","albedo":[1,1,1],"roughness":1,"metallic":1})", kSphere, 0.5, 1},
      {"GGX roughness 1 dielectric base", R"({"type":"microfacet","albedo":[1,1,1],"roughness":1,"metallic":0})", kSphere, 0.5, 1},
      {"GGX roughness 0 dielectric base", R"({"type":"microfacet","albedo":[1,1,1],"roughness":0,"metallic":0})", kCube, 0.5, 1},
      {"Blinn-Phong exponent 1e5", R"({"type":"phong","kd":[0,0,0],"ks":[1,1,1],"shininess":100000})", kSphere, 0.5, 1.02},
      {"Blinn-Phong kd+ks=1 exponent 1e5", R"({"type":"phong","kd":[0.5,0.5,0.5],"ks":[0.5,0.5,0.5],"shininess":100000})", kCube, 0.5, 1.01},
  };
  for (const Case& c : cases) {
    const Result r = renderJson(materialFurnace(c.material, c.shape));
    const Estimate e = imageMean(r.film);
    INFO(c.name << ": mean " << e.mean << " +- " << e.sigma << ", nan " << r.counter(Counters::nan_samples));
    CHECK(r.counter(Counters::nan_samples) == 0);
    CHECK(allFinite(r.image));
    CHECK(e.mean >= c.lo - 4 * e.sigma - 2e-3);
    CHECK(e.mean <= c.hi + 4 * e.sigma + 2e-3);
  }
}

// cos(theta) -> 0 for every BSDF: a floor seen and lit at grazing angles (camera 1e-3 above it, the
// point light 1e-3 above the far horizon) and rays exactly parallel to it. Without the grazing early-outs,
// GGX's Smith G and 1/(4 cos cos) give Inf * 0 = NaN, refraction at cos = 0 takes sqrt of a negative.
TEST_CASE("grazing_finite: every material at grazing incidence and rays parallel to a plane stay finite",
          "[stability][grazing]") {
  const char* materials[] = {
      R"({"type":"diffuse","albedo":[0.8,0.8,0.8]})",
      R"({"type":"phong","kd":[0.3,0.3,0.3],"ks":[0.7,0.7,0.7],"shininess":100000})",
      R"({"type":"microfacet","albedo":[0.9,0.9,0.9],"roughness":0,"metallic":1})",
      R"({"type":"microfacet","albedo":[0.9,0.9,0.9],"roughness":0.05,"metallic":0})",
      R"({"type":"microfacet","albedo":[0.9,0.9,0.9],"roughness":1,"metallic":0.5})",
      R"({"type":"mirror","albedo":[1,1,1]})",
      R"({"type":"dielectric","ior":1.0})",
      R"({"type":"dielectric","ior":2.4})",
      // mip level selection at extreme derivatives: a trilinear checker seen edge-on (footprint -> Inf)
      R"({"type":"diffuse","albedo":{"checker":{"scale":64,"a":[0.1,0.1,0.1],"b":[0.9,0.9,0.9]},"filter":"trilinear"}})",
  };
  for (const char* m : materials) {
    for (double camY : {1e-3, 0.0}) {  // 0: the camera in the plane, the middle rays parallel to it
      for (const char* mode : {"path", "whitted", "raster"}) {
        const std::string scene = std::string(R"({"film":{"width":16,"height":16},
          "camera":{"position":[0,)") + num(camY) + R"(,0],"look_at":[0,)" + num(camY) + R"(,-1],"up":[0,1,0],"fov_y":2,"far":100000},
          "render":{"mode":")" + mode + R"(","spp":4,"max_depth":4},
          "materials":{"m":)" + m + R"(},
          "shapes":[{"type":"mesh","positions":[-1e4,0,1, 1e4,0,1, 1e4,0,-1e4, -1e4,0,-1e4],"indices":[0,1,2, 0,2,3],
                     "uvs":[0,0, 1,0, 1,1, 0,1],"material":"m"}],
          "lights":[{"type":"point","position":[0,1e-3,-1000],"intensity":[1e6,1e6,1e6]},
                    {"type":"directional","direction":[0,-1e-4,-1],"irradiance":[1,1,1]},
                    {"type":"environment","radiance":[0.2,0.2,0.2]}]})";
        const Result r = renderJson(scene);
        INFO(m << " camera y " << camY << " mode " << mode << ": nan " << r.counter(Counters::nan_samples));
        CHECK(r.counter(Counters::nan_samples) == 0);
        CHECK(allFinite(r.image));
      }
    }
  }
}

namespace {
// A diffuse floor (rho = 0.5) under a tiny sphere light (r = 1e-3, Le = 1e6, 1 unit up); the view,
// from straight above, excludes the light itself. Exact irradiance of a sphere fully above the horizon:
// E = pi Le (r/d)^2 cos(theta), so the floor radiance is rho Le r^2 cos / d^2.
std::string tinyLight(const std::string& extraRender = "", double viewX = 1.0, double radius = 1e-3) {
  return std::string(R"({"film":{"width":16,"height":16},
    "camera":{"type":"orthographic","position":[)") + num(viewX) + R"(,5,0],"look_at":[)" + num(viewX) + R"(,0,0],"up":[0,0,-1],"height":1},
    "render":{"spp":16,"max_depth":2)" + extraRender + R"(},
    "materials":{"floor":{"type":"diffuse","albedo":[0.5,0.5,0.5]},
                 "lamp":{"type":"diffuse","albedo":[0,0,0],"emission":[1e6,1e6,1e6]}},
    "shapes":[{"type":"mesh","positions":[-10,0,-10, 10,0,-10, 10,0,10, -10,0,10],"indices":[0,2,1, 0,3,2],"material":"floor"},
              {"type":"sphere","center":[0,1,0],"radius":)" + num(radius) + R"(,"material":"lamp"}]})";
}
}  // namespace

// Emission 1e6 on a light of radius 1e-3: NEE must carry it without loss (a pdf of 1 / solid angle that
// underflows or a cone test in float cancels to zero), and a pixel that sees the emitter keeps its full
// 1e6 unless `render.clamp` is set explicitly (no silent clamp); with clamp = 10 no pixel exceeds 10.
TEST_CASE("firefly_clamp: a tiny 1e6 light is unbiased under NEE - clamping happens only when asked",
          "[stability][fireflies]") {
  SECTION("NEE of the tiny light matches the analytic irradiance per pixel") {
    const Result r = renderJson(tinyLight());
    int bad = 0;
    for (int y = 0; y < 16; ++y)
      for (int x = 0; x < 16; ++x) {
        double ref = 0;
        for (int j = 0; j < 8; ++j)
          for (int i = 0; i < 8; ++i) {
            const double px = 1.0 + ((x + (i + 0.5) / 8.0) / 16.0 - 0.5);
            const double pz = ((y + (j + 0.5) / 8.0) / 16.0 - 0.5);
            const double d2 = px * px + 1.0 + pz * pz;
            ref += 0.5 * 1e6 * 1e-6 * (1.0 / std::sqrt(d2)) / d2;
          }
        ref /= 64.0;
        const double v = pixelMean(r.film.pixel(x, y), 0), s = std::sqrt(varOfMean(r.film.pixel(x, y), 0));
        if (std::fabs(v - ref) > 4 * s + 0.01 * ref) {
          if (bad < 5) UNSCOPED_INFO("pixel " << x << "," << y << ": " << v << " vs " << ref << " +- " << s);
          ++bad;
        }
      }
    CHECK(bad == 0);
    CHECK(r.counter(Counters::nan_samples) == 0);
  }
  SECTION("a pixel covered by the emitter is 1e6 without clamp and <= 10 with clamp 10") {
    // View centred on the light, which is now 0.2 in radius: the central pixels are fully covered.
    const Result open = renderJson(tinyLight("", 0.0, 0.2));
    const Result clamped = renderJson(tinyLight(R"(,"clamp":10)", 0.0, 0.2));
    CHECK(maxValue(open.image) == Approx(1e6).epsilon(1e-6));
    CHECK(maxValue(clamped.image) <= 10.f);
    CHECK(allFinite(open.image));
  }
}

// CONTRACT §2: up parallel to the view direction has no defined roll; the parser must say so at
// /camera/up instead of building a NaN basis. fov near 0 and near 180 degrees must not NaN either (tan
// of 89.95 degrees is large but finite; a tiny fov makes every ray the view direction).
TEST_CASE("camera_degenerate: up parallel to view is an error at /camera/up - fov 1e-3 and 179.9 render finite",
          "[stability][camera]") {
  const std::string rest = R"(,"materials":{"m":{"type":"diffuse","albedo":[0.5,0.5,0.5]}},
    "shapes":[{"type":"mesh","positions":[-50,0,-50, 50,0,-50, 50,0,50, -50,0,50],"indices":[0,2,1, 0,3,2],"material":"m"}],
    "lights":[{"type":"point","position":[0,3,0],"intensity":[10,10,10]}]})";
  for (const char* up : {"[0,-1,0]", "[0,1,0]", "[0,-3e-9,0]"}) {
    std::string pointer;
    try {
      parse(std::string(R"({"film":{"width":8,"height":8},"camera":{"position":[0,5,0],"look_at":[0,0,0],"up":)") + up +
            "}" + rest);
    } catch (const SceneError& e) {
      pointer = e.pointer();
      INFO(e.what());
    }
    INFO("up " << up);
    CHECK(pointer == "/camera/up");
  }
  for (double fov : {1e-3, 179.9}) {
    for (const char* mode : {"path", "raster"}) {
      const Result r = renderJson(std::string(R"({"film":{"width":16,"height":16},
        "camera":{"position":[0.3,2,2],"look_at":[0,0,0],"up":[0,1,0],"fov_y":)") + num(fov) +
                                  R"(},"render":{"mode":")" + mode + R"(","spp":4,"max_depth":2})" + rest);
      INFO("fov " << fov << " mode " << mode);
      CHECK(allFinite(r.image));
      CHECK(r.counter(Counters::nan_samples) == 0);
      CHECK(maxValue(r.image) > 0.f);
      dump(r.image, std::string("fov_") + num(fov) + "_" + mode);
      if (fov < 1) {
        // A 1e-3 degree view of a smooth lit floor is uniform: every pixel within 0.1 % of the centre.
        const float c = r.image.at(8, 8).x;
        float worst = 0;
        int wx = 0, wy = 0;
        for (int y = 0; y < 16; ++y)
          for (int x = 0; x < 16; ++x)
            if (std::fabs(r.image.at(x, y).x - c) / c > worst) {
              worst = std::fabs(r.image.at(x, y).x - c) / c;
              wx = x, wy = y;
            }
        INFO("centre " << c << ", worst pixel " << wx << "," << wy << " = " << r.image.at(wx, wy).x);
        CHECK(worst < 1e-3f);
      }
    }
  }
}

// With float sums a pixel stops accumulating once the sum is 2^24 times a sample (1e7 samples of 0.1 in
// float sum to 1.25e6, not 1e6): the film must keep double (or compensated) sums end to end.
TEST_CASE("accum_precision: 1e7 samples through the render loop keep a relative precision of 1e-6",
          "[stability][accumulation]") {
  SceneDesc d;
  d.film = {1, 1};
  d.render.spp = 10'000'000;
  d.render.threads = 1;
  LightDesc env;
  env.type = LightType::Environment;
  env.radiance = Color(0.1f, 0.3f, 0.7f);
  d.lights.push_back(env);
  const Result r = renderDesc(d);
  CHECK(r.report.spp == 10'000'000u);
  CHECK(r.film.pixel(0, 0).n == 10'000'000u);
  const Color m = r.film.mean(0, 0);
  CHECK(double(m.x) == Approx(double(0.1f)).epsilon(1e-6));
  CHECK(double(m.y) == Approx(double(0.3f)).epsilon(1e-6));
  CHECK(double(m.z) == Approx(double(0.7f)).epsilon(1e-6));
  CHECK(std::isfinite(r.film.errorEstimate()));
  CHECK(r.film.errorEstimate() < 1e-3);
}

namespace {
// A glossy quad (normal +y), a diffuse sphere and a point light, all rotated by `deg` about +x: at 90 the
// quad normal is +z, at -90 it is -z, and -90 + 1e-5 is just off the pole of a frame construction.
std::string rotatedScene(double deg) {
  const glm::dmat4 R = glm::rotate(glm::dmat4(1.0), glm::radians(deg), glm::dvec3(1, 0, 0));
  auto P = [&](double x, double y, double z) { return vec(Vec3(R * glm::dvec4(x, y, z, 1.0))); };
  const std::string xf = R"("transform":[{"rotate":{"axis":[1,0,0],"degrees":)" + num(deg) + "}}]";
  return std::string(R"({"film":{"width":24,"height":24},
    "camera":{"position":)") + P(0.5, 2.5, 3) + R"(,"look_at":)" + P(0, 0, 0) + R"(,"up":)" + P(0, 1, 0) + R"(,"fov_y":45},
    "render":{"spp":16,"max_depth":1},
    "materials":{"gloss":{"type":"microfacet","albedo":[0.8,0.8,0.8],"roughness":0.4,"metallic":1},
                 "phong":{"type":"phong","kd":[0.3,0.3,0.3],"ks":[0.5,0.5,0.5],"shininess":200},
                 "white":{"type":"diffuse","albedo":[0.7,0.7,0.7]}},
    "shapes":[{"type":"mesh","positions":[-2,0,-2, 2,0,-2, 2,0,2, -2,0,2],"indices":[0,2,1, 0,3,2],"material":"gloss",)" + xf + R"(},
              {"type":"mesh","positions":[-2,0.001,-2, 0,0.001,-2, 0,0.001,0, -2,0.001,0],"indices":[0,2,1, 0,3,2],"material":"phong",)" + xf + R"(},
              {"type":"sphere","center":[0.6,0.5,0.4],"radius":0.5,"material":"white",)" + xf + R"(}],
    "lights":[{"type":"point","position":)" + P(-0.5, 2, 1) + R"(,"intensity":[8,8,8]}]})";
}
}  // namespace

// A tangent frame that degenerates near n = +-z (Frisvad's original 1/(1 + n.z) at n.z = -1, or a
// cross product with a fixed axis) shades the pole-facing copies differently or NaNs them: the scene must
// be invariant under a rotation that puts its surface normals exactly on, or 1e-5 degrees off, +-z.
TEST_CASE("frame_pole_invariance: glossy shading is unchanged when normals are rotated onto or next to +-z",
          "[stability][frame]") {
  const Result ref = renderJson(rotatedScene(0.0));
  REQUIRE(maxValue(ref.image) > 0.05f);
  for (double deg : {90.0, -90.0, -90.0 + 1e-5, 90.0 - 1e-5, 180.0}) {
    const Result r = renderJson(rotatedScene(deg));
    const ZReport z = zTest(ref.film, r.film, 4.0, 2e-3);
    INFO("rotation " << deg << ": frac |z|>4 " << z.fracOver << ", max |z| " << z.maxAbsZ << ", mean z " << z.meanZ);
    CHECK(r.counter(Counters::nan_samples) == 0);
    CHECK(allFinite(r.image));
    CHECK(z.fracOver <= 0.01);
    CHECK(std::fabs(z.meanZ) < 5.0);
  }
}
