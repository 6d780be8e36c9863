// The spot light (KHR_lights_punctual's cone, docs/scene-format.md) in every mode: the radiance of a
// diffuse floor under it against the analytic rho/pi * I cos / d^2 * falloff inside the inner cone,
// between the cones and outside the outer one (path with each light-sampling strategy, Whitted,
// raster), the shadow of an occluder in its cone, and raster's perspective shadow map (hard and PCSS).
#include <catch2/catch.hpp>

#include <cmath>
#include <string>

#include "renderer/render/Render.h"
#include "renderer/scene/SceneParser.h"
#include "renderer/shading/Lights.h"

using namespace lucent;

namespace {

constexpr int kRes = 32;
constexpr double kView = 2.0;               // the orthographic view: [-1, 1]^2 of the floor
constexpr double kRho = 0.5, kI = 2 * kPi;  // peak radiance rho I / (pi h^2) = 1 at h = 1
constexpr double kH = 1.0;                  // the spot's height above the floor
constexpr double kInner = 20.0, kOuter = 40.0;
constexpr double kOcc = 0.1;  // the occluder: a black square |x|, |z| < kOcc at height kH / 2

std::string spotScene(const std::string& mode, const std::string& extraRender, bool occluder, double outer = kOuter,
                      double radius = 0.0) {
  // 64 samples per pixel in every mode: the box filter's edge pixels (a shadow's edge in raster too,
  // which is supersampled by its jittered passes) are then within 1 % of their coverage.
  const int spp = 64;
  std::string shapes = R"({"type": "mesh", "positions": [-3, 0, -3, 3, 0, -3, 3, 0, 3, -3, 0, 3],
                           "indices": [0, 2, 1, 0, 3, 2], "material": "floor"})";
  if (occluder)
    shapes += R"(, {"type": "mesh", "positions": [-0.1, 0.5, -0.1, 0.1, 0.5, -0.1, 0.1, 0.5, 0.1, -0.1, 0.5, 0.1],
                    "indices": [0, 2, 1, 0, 3, 2], "material": "black"})";
  return R"({"film": {"width": 32, "height": 32},
    "camera": {"type": "orthographic", "position": [0, 5, 0], "look_at": [0, 0, 0], "up": [0, 0, -1], "height": 2},
    "render": {"mode": ")" +
         mode + R"(", "spp": )" + std::to_string(spp) + R"(, "max_depth": 1, "seed": 5)" + extraRender + R"(},
    "materials": {"floor": {"type": "diffuse", "albedo": [0.5, 0.5, 0.5]},
                  "black": {"type": "diffuse", "albedo": [0, 0, 0]}},
    "shapes": [)" +
         shapes + R"(],
    "lights": [{"type": "spot", "position": [0, 1, 0], "direction": [0, -1, 0], "intensity": [6.283185307, 6.283185307, 6.283185307],
                "inner_angle": 20, "outer_angle": )" +
         std::to_string(outer) + R"(, "radius": )" + std::to_string(radius) + R"(}]})";
}

struct Result {
  Image image;
  RenderReport report;
};

Result renderDoc(const std::string& doc) {
  auto scene = std::make_shared<const SceneDesc>(parseScene(doc, {}));
  RenderSession session(scene);
  StopToken stop;
  RenderReport report = render(session, {}, stop);
  return {session.film().resolve(), std::move(report)};
}

// The floor point at film position (px, py): x right, -z up the image.
Vec3 floorPoint(double px, double py) {
  return Vec3(float((px / kRes - 0.5) * kView), 0.f, float((py / kRes - 0.5) * kView));
}

double falloff(double cosT, double outer) {
  const double ci = std::cos(glm::radians(kInner)), co = std::cos(glm::radians(outer));
  if (cosT <= co) return 0.0;
  if (cosT >= ci) return 1.0;
  const double t = (cosT - co) / (ci - co);
  return t * t;
}

// The exact radiance of the floor at p: rho/pi * I cos / d^2 * falloff, with cos the same angle for the
// floor's normal and the spot's axis (both vertical). Zero in the occluder's shadow and under it.
double radianceAt(const Vec3& p, bool occluder, double outer) {
  if (occluder && std::abs(p.x) < kOcc && std::abs(p.z) < kOcc) return 0.0;                  // the black square
  if (occluder && std::abs(p.x) * 0.5 < kOcc && std::abs(p.z) * 0.5 < kOcc) return 0.0;  // its shadow
  const double d2 = double(p.x) * p.x + double(p.z) * p.z + kH * kH, cosT = kH / std::sqrt(d2);
  return kRho / kPi * kI * cosT / d2 * falloff(cosT, outer);
}

// The box-filtered pixel: the radiance averaged over 16x16 midpoints of its area.
double pixelReference(int x, int y, bool occluder, double outer = kOuter) {
  double sum = 0;
  for (int j = 0; j < 16; ++j)
    for (int i = 0; i < 16; ++i) sum += radianceAt(floorPoint(x + (i + 0.5) / 16, y + (j + 0.5) / 16), occluder, outer);
  return sum / 256.0;
}

// Where the pixel lies with respect to the cones (by its corners): 0 inside the inner cone, 1 between
// the cones, 2 outside the outer cone, -1 straddling a cone's edge.
int region(int x, int y, double outer = kOuter) {
  int r = -2;
  for (int c = 0; c < 4; ++c) {
    const Vec3 p = floorPoint(x + (c & 1), y + (c >> 1));
    const double ang = glm::degrees(std::atan(std::sqrt(double(p.x) * p.x + double(p.z) * p.z) / kH));
    const int k = ang < kInner ? 0 : ang < outer ? 1 : 2;
    if (r == -2) r = k;
    else if (r != k) return -1;
  }
  return r;
}

struct Errors {
  double worst[3] = {0, 0, 0};  // per region, relative to the peak radiance 1
  int count[3] = {0, 0, 0};
  double worstAll = 0;
};

Errors compare(const Image& img, bool occluder, double outer = kOuter) {
  Errors e;
  for (int y = 0; y < kRes; ++y)
    for (int x = 0; x < kRes; ++x) {
      const double err = std::abs(double(img.at(x, y).x) - pixelReference(x, y, occluder, outer));
      e.worstAll = std::max(e.worstAll, err);
      const int r = region(x, y, outer);
      if (r >= 0) e.worst[r] = std::max(e.worst[r], err), ++e.count[r];
    }
  return e;
}

void checkAnalytic(const Errors& e, double tol) {
  INFO("worst |error| inside the inner cone " << e.worst[0] << " (" << e.count[0] << " px), between the cones "
                                              << e.worst[1] << " (" << e.count[1] << " px), outside "
                                              << e.worst[2] << " (" << e.count[2] << " px), anywhere " << e.worstAll);
  CHECK(e.count[0] >= 60);
  CHECK(e.count[1] >= 200);
  CHECK(e.count[2] >= 200);
  CHECK(e.worst[0] < tol);
  CHECK(e.worst[1] < tol);
  CHECK(e.worst[2] < 1e-6);  // exactly black: no light beyond the outer cone
  CHECK(e.worstAll < 2 * tol);
}

}  // namespace

TEST_CASE("spot falloff: 1 inside the inner cone, the extension's t^2 between, 0 outside", "[spot]") {
  const float ci = std::cos(0.3f), co = std::cos(0.6f);
  CHECK(spotFalloff(1.f, ci, co) == 1.f);
  CHECK(spotFalloff(ci, ci, co) == 1.f);
  CHECK(spotFalloff(co, ci, co) == 0.f);
  CHECK(spotFalloff(std::cos(0.7f), ci, co) == 0.f);
  const float c = 0.5f * (ci + co);
  CHECK(spotFalloff(c, ci, co) == Approx(0.25f).epsilon(1e-5));
  // Equal cones: a hard edge, no division by zero.
  CHECK(spotFalloff(std::cos(0.29f), ci, ci) == 1.f);
  CHECK(spotFalloff(std::cos(0.31f), ci, ci) == 0.f);
}

TEST_CASE("spot light: path tracing matches the analytic radiance in and between the cones, for every strategy",
          "[spot][path]") {
  for (const char* strategy : {"mis", "light", "bsdf"}) {
    INFO("light_sampling " << strategy);
    const Result r = renderDoc(spotScene("path", std::string(R"(, "light_sampling": ")") + strategy + "\"", false));
    checkAnalytic(compare(r.image, false), 0.01);
    CHECK(r.report.counters[Counters::nan_samples] == 0);
    // Only the floor inside the outer cone (a disc of radius tan 40 = 0.84: 55 % of the view) gets light
    // samples; outside it the spot sends nothing, so no sample (and no shadow ray) is spent there.
    const double perCamera = double(r.report.counters[Counters::light_samples]) /
                             double(r.report.counters[Counters::camera_rays]);
    INFO("light samples per camera ray " << perCamera);
    CHECK(perCamera > 0.5);
    CHECK(perCamera < 0.58);
  }
}

TEST_CASE("spot light: Whitted matches the analytic radiance", "[spot][whitted]") {
  const Result r = renderDoc(spotScene("whitted", "", false));
  checkAnalytic(compare(r.image, false), 0.01);
}

TEST_CASE("spot light: raster (Blinn-Phong with the cone falloff) matches the analytic radiance", "[spot][raster]") {
  const Result r = renderDoc(spotScene("raster", "", false));
  checkAnalytic(compare(r.image, false), 0.015);
}

TEST_CASE("spot light: an occluder in the cone casts its shadow in every mode", "[spot][shadow]") {
  for (const char* mode : {"path", "whitted", "raster"}) {
    INFO("mode " << mode);
    const Result r = renderDoc(spotScene(mode, "", true));
    const Errors e = compare(r.image, true);
    INFO("worst |error| " << e.worstAll);
    CHECK(e.worstAll < 0.03);
    WARN(mode << ": worst |error| with the occluder " << e.worstAll);
    // In the shadow beside the occluder (x in [0.125, 0.1875], its shadow reaches 0.2): dark, while the
    // same distance outside the cone's axis without the occluder is lit near the peak.
    for (int y : {14, 16, 17}) {
      CHECK(r.image.at(18, y).x < 0.01f);
      CHECK(r.image.at(13, y).x < 0.01f);
    }
    CHECK(r.image.at(21, 16).x > 0.8f);
    if (std::string(mode) == "raster") {
      // One perspective face for a 40-degree spot (a point light's cube map would be 6 passes).
      CHECK(r.report.counters[Counters::shadow_map_passes] == 1);
    } else {
      CHECK(r.report.counters[Counters::shadow_rays] > 0);
    }
  }
}

TEST_CASE("spot light: raster shadow maps, hard and PCSS soft, and a wide cone on a cube map", "[spot][raster][shadow]") {
  // Along the row through the shadow's middle, from the shadow (x = 0.15) out into the light: the soft
  // shadow (a light of radius 0.2: penumbra about 0.2 wide on the floor) passes more pixels between
  // dark and lit than the hard one.
  auto transition = [](const Image& img) {
    int n = 0;
    for (int x = 16; x < 26; ++x) {
      const double ref = pixelReference(x, 16, false);
      const double v = img.at(x, 16).x / ref;
      if (v > 0.05 && v < 0.95) ++n;
    }
    return n;
  };
  const Result hard = renderDoc(spotScene("raster", "", true));
  const Result soft = renderDoc(spotScene("raster", "", true, kOuter, 0.2));
  const int nHard = transition(hard.image), nSoft = transition(soft.image);
  INFO("pixels in the penumbra: hard " << nHard << ", soft " << nSoft);
  CHECK(nHard <= 1);
  CHECK(nSoft >= 2);
  CHECK(soft.report.plan.has(Effect::SoftShadows));
  // The penumbra's inner end stays dark, the outer end lit.
  CHECK(soft.image.at(17, 16).x < 0.1f);
  CHECK(soft.image.at(24, 16).x > 0.9f * float(pixelReference(24, 16, false)));

  // A 75-degree cone does not fit one face: a cube map, and still the analytic answer with its shadow.
  const Result wide = renderDoc(spotScene("raster", "", true, 75.0));
  CHECK(wide.report.counters[Counters::shadow_map_passes] == 6);
  const Errors e = compare(wide.image, true, 75.0);
  INFO("wide cone: worst |error| " << e.worstAll);
  CHECK(e.worstAll < 0.03);
}

TEST_CASE("spot light: the planner counts it as a delta light - auto mode picks raster", "[spot][plan]") {
  const SceneDesc s = parseScene(spotScene("auto", "", true), {});
  const Plan p = plan(s, s.render);
  CHECK(p.mode == RenderMode::Raster);
  CHECK(p.has(Effect::DirectLighting));
  CHECK(p.has(Effect::Shadows));
  CHECK(p.has(Effect::ShadowMaps));
  CHECK_FALSE(p.has(Effect::SoftShadows));  // radius 0
}
