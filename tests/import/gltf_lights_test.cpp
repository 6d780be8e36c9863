// glTF cameras and KHR_lights_punctual lights: node transforms (lights and cameras look down their node's
// -Z), the extension's photometric units, the shape's transform, errors at their pointers; and a scene
// Blender exported (tests/data/blender/make_blender_lights.py) rendered through its own camera: the
// spot's lit disc where its cones predict, a known object at a known pixel.
#include <catch2/catch.hpp>

#include <nlohmann/json.hpp>

#include <fstream>
#include <unistd.h>

#include "ImportTestUtil.h"
#include "renderer/core/Error.h"
#include "renderer/geometry/MeshImport.h"

using namespace lucent;
using nlohmann::json;
namespace fs = std::filesystem;

namespace {

const auto kBlender = test::dataDir() / "blender";

// A folder of its own for the hand-written files of one test.
struct TempDir {
  fs::path path;
  explicit TempDir(const std::string& name)
      : path(fs::temp_directory_path() / ("lucent_" + name + "_" + std::to_string(::getpid()))) {
    fs::create_directories(path);
  }
  ~TempDir() {
    std::error_code ec;
    fs::remove_all(path, ec);
  }
};

// A glTF with one triangle (so it is a shape) and the given nodes, cameras and lights.
json gltfWith(json nodes, json cameras, json lights) {
  json doc = json::parse(R"({
    "asset": {"version": "2.0"},
    "buffers": [{"byteLength": 36, "uri": "data:application/octet-stream;base64,AAAAAAAAAAAAAAAAAACAPwAAAAAAAAAAAAAAAAAAgD8AAAAA"}],
    "bufferViews": [{"buffer": 0, "byteLength": 36}],
    "accessors": [{"bufferView": 0, "componentType": 5126, "count": 3, "type": "VEC3",
                   "min": [0, 0, 0], "max": [1, 1, 0]}],
    "meshes": [{"primitives": [{"attributes": {"POSITION": 0}}]}]
  })");
  nodes.push_back({{"mesh", 0}});
  json roots = json::array();
  for (std::size_t i = 0; i < nodes.size(); ++i) roots.push_back(i);
  doc["nodes"] = nodes;
  doc["scenes"] = {{{"nodes", roots}}};
  doc["scene"] = 0;
  if (!cameras.empty()) doc["cameras"] = cameras;
  if (!lights.empty()) {
    doc["extensions"]["KHR_lights_punctual"]["lights"] = lights;
    doc["extensionsUsed"] = {"KHR_lights_punctual"};
  }
  return doc;
}

SceneDesc parseIn(const fs::path& dir, const json& gltf, const std::string& sceneTail) {
  std::ofstream(dir / "m.gltf") << gltf.dump();
  ParseOptions opt;
  opt.base_dir = dir;
  return parseScene(R"({"film": {"width": 40, "height": 20}, "materials": {"d": {"type": "diffuse"}}, )" + sceneTail, opt);
}

std::string warningsOf(const SceneDesc& d) {
  std::string all;
  for (const SceneWarning& w : d.warnings) all += w.pointer + ": " + w.message + "\n";
  return all;
}

void checkVec(const Vec3& v, const Vec3& want, float tol = 1e-5f) {
  INFO("got (" << v.x << ", " << v.y << ", " << v.z << "), want (" << want.x << ", " << want.y << ", " << want.z << ")");
  CHECK(glm::length(v - want) < tol);
}

}  // namespace

TEST_CASE("gltf lights: node transforms, -Z, photometric units, range, and the shape's transform", "[gltf][lights]") {
  TempDir dir("gltf_lights");
  // Node 0: a parent turned 90 degrees about +Y (its -Z becomes -X) and moved to (1, 2, 3); its child
  // (node 1) moved 1 along the parent's -Z places the spot at (0, 2, 3), shining along -X.
  // Node 2: a directional light turned -90 degrees about X (its -Z points down, -Y).
  // Node 3: a point light at (0, 5, 0) with a range.
  const json nodes = json::parse(R"([
    {"translation": [1, 2, 3], "rotation": [0, 0.7071067811865476, 0, 0.7071067811865476], "children": [1]},
    {"translation": [0, 0, -1], "extensions": {"KHR_lights_punctual": {"light": 0}}},
    {"rotation": [-0.7071067811865476, 0, 0, 0.7071067811865476], "extensions": {"KHR_lights_punctual": {"light": 1}}},
    {"translation": [0, 5, 0], "extensions": {"KHR_lights_punctual": {"light": 2}}}
  ])");
  const json lights = json::parse(R"([
    {"type": "spot", "color": [1, 0.5, 0.25], "intensity": 683, "spot": {"innerConeAngle": 0.2, "outerConeAngle": 0.5}},
    {"type": "directional", "intensity": 1366},
    {"type": "point", "intensity": 68.3, "range": 10}
  ])");
  const json gltf = gltfWith(nodes, json::array(), lights);
  // (root nodes 0, 2, 3 and the mesh; node 1 is a child)
  json g = gltf;
  g["scenes"][0]["nodes"] = {0, 2, 3, 4};
  SceneDesc d = parseIn(dir.path, g, R"("shapes": [{"type": "gltf", "file": "m.gltf", "material": "d"}],
      "lights": [{"type": "point", "position": [0, 9, 0], "intensity": [1, 1, 1]}]})");
  REQUIRE(d.lights.size() == 4);  // the file's three, then the document's
  const LightDesc& spot = d.lights[0];
  CHECK(spot.type == LightType::Spot);
  checkVec(spot.position, {0, 2, 3});
  checkVec(spot.direction, {-1, 0, 0});
  checkVec(spot.intensity, {1, 0.5f, 0.25f});  // 683 cd = 1 W/sr
  CHECK(spot.inner_angle == Approx(0.2f));
  CHECK(spot.outer_angle == Approx(0.5f));
  const LightDesc& sun = d.lights[1];
  CHECK(sun.type == LightType::Directional);
  checkVec(sun.direction, {0, -1, 0});
  checkVec(sun.irradiance, {2, 2, 2});  // 1366 lux = 2 W/m^2
  const LightDesc& point = d.lights[2];
  CHECK(point.type == LightType::Point);
  checkVec(point.position, {0, 5, 0});
  checkVec(point.intensity, {0.1f, 0.1f, 0.1f});
  CHECK(d.lights[3].position == Vec3(0, 9, 0));
  const std::string all = warningsOf(d);
  INFO(all);
  CHECK_THAT(all, Catch::Contains("/shapes/0/file: /extensions/KHR_lights_punctual/lights/2/range: 10 ignored"));
  CHECK(all.find("KHR_lights_punctual is not supported") == std::string::npos);

  // The shape's transform moves and turns the lights with the model: scale 2 then 90 degrees about +Z.
  d = parseIn(dir.path, g, R"("shapes": [{"type": "gltf", "file": "m.gltf", "material": "d",
      "transform": [{"scale": [2, 2, 2]}, {"rotate": {"axis": [0, 0, 1], "degrees": 90}}]}]})");
  REQUIRE(d.lights.size() == 3);
  checkVec(d.lights[0].position, {-4, 0, 6}, 1e-4f);
  checkVec(d.lights[0].direction, {0, -1, 0});
  checkVec(d.lights[1].direction, {1, 0, 0});
  checkVec(d.lights[2].position, {-10, 0, 0}, 1e-4f);
}

TEST_CASE("gltf lights: invalid values are errors at the shape's file, naming the light", "[gltf][lights][errors]") {
  TempDir dir("gltf_light_errors");
  const json node = json::parse(R"([{"extensions": {"KHR_lights_punctual": {"light": 0}}}])");
  const std::string tail = R"("shapes": [{"type": "gltf", "file": "m.gltf", "material": "d"}]})";
  struct Case {
    const char* light;
    const char* message;
  };
  const Case cases[] = {
      {R"({"type": "spot", "spot": {"innerConeAngle": 0.6, "outerConeAngle": 0.5}})", "/spot/innerConeAngle"},
      {R"({"type": "spot", "spot": {"outerConeAngle": 2.0}})", "/spot/outerConeAngle"},
      {R"({"type": "point", "intensity": -1})", "/intensity"},
      {R"({"type": "area"})", "/type: 'area'"},
  };
  for (const Case& c : cases) {
    INFO(c.light);
    try {
      parseIn(dir.path, gltfWith(node, json::array(), json::array({json::parse(c.light)})), tail);
      FAIL("no error");
    } catch (const SceneError& e) {
      CHECK(e.pointer() == "/shapes/0/file");
      CHECK_THAT(e.what(), Catch::Contains("/extensions/KHR_lights_punctual/lights/0"));
      CHECK_THAT(e.what(), Catch::Contains(c.message));
    }
  }
  // A node naming a light that does not exist.
  try {
    parseIn(dir.path, gltfWith(json::parse(R"([{"extensions": {"KHR_lights_punctual": {"light": 3}}}])"),
                               json::array(), json::array({json::parse(R"({"type": "point"})")})),
            tail);
    FAIL("no error");
  } catch (const SceneError& e) {
    CHECK(e.pointer() == "/shapes/0/file");
    CHECK_THAT(e.what(), Catch::Contains("light 3 does not exist"));
  }
}

TEST_CASE("gltf cameras: perspective and orthographic from the file, with the node transform", "[gltf][camera]") {
  TempDir dir("gltf_cameras");
  // Camera 0 (perspective) at (0, 1, 5) turned 30 degrees about +Y; camera 1 (orthographic) placed by a
  // node scaled by 2, looking down (-90 degrees about X).
  const json nodes = json::parse(R"([
    {"translation": [0, 1, 5], "rotation": [0, 0.25881904510252074, 0, 0.9659258262890683], "camera": 0},
    {"translation": [0, 10, 0], "rotation": [-0.7071067811865476, 0, 0, 0.7071067811865476], "scale": [2, 2, 2],
     "camera": 1}
  ])");
  const json cameras = json::parse(R"([
    {"type": "perspective", "perspective": {"yfov": 0.5, "aspectRatio": 2.0, "znear": 0.05, "zfar": 50}},
    {"type": "orthographic", "orthographic": {"xmag": 3, "ymag": 1.5, "znear": 0, "zfar": 20}}
  ])");
  const json gltf = gltfWith(nodes, cameras, json::array());
  const std::string shapes = R"("shapes": [{"type": "gltf", "file": "m.gltf", "material": "d"}]})";

  SceneDesc d = parseIn(dir.path, gltf, R"("camera": {"type": "gltf", "shape": 0}, )" + shapes);
  const CameraDesc& c = d.camera;
  CHECK(c.type == CameraType::Perspective);
  checkVec(c.position, {0, 1, 5});
  // -Z turned 30 degrees about +Y: (-sin 30, 0, -cos 30).
  checkVec(glm::normalize(c.look_at - c.position), {-0.5f, 0, -0.8660254f});
  checkVec(glm::normalize(c.up), {0, 1, 0});
  CHECK(c.fov_y == Approx(glm::degrees(0.5f)));
  CHECK(c.near == Approx(0.05f));
  CHECK(c.near_given);
  CHECK(c.far == Approx(50.f));
  CHECK(c.far_given);
  // aspectRatio 2 = the film's 40 x 20: nothing to say; the unused orthographic camera is said.
  std::string all = warningsOf(d);
  CHECK(all.find("aspectRatio") == std::string::npos);
  CHECK_THAT(all, Catch::Contains("/shapes/0/file: /cameras: 1 camera(s) ignored"));

  d = parseIn(dir.path, gltf, R"("camera": {"type": "gltf", "shape": 0, "camera": 1}, )" + shapes);
  CHECK(d.camera.type == CameraType::Orthographic);
  checkVec(d.camera.position, {0, 10, 0});
  checkVec(glm::normalize(d.camera.look_at - d.camera.position), {0, -1, 0});
  checkVec(glm::normalize(d.camera.up), {0, 0, -1});
  CHECK(d.camera.height == Approx(2 * 1.5f * 2));  // 2 ymag, times the node's scale
  CHECK_FALSE(d.camera.near_given);                 // znear 0: the ray tracers start at the eye
  CHECK(d.camera.far == Approx(40.f));
  all = warningsOf(d);
  CHECK(all.find("xmag / ymag") == std::string::npos);  // 3 / 1.5 = the film's aspect 2

  // The shape's transform moves the camera with the model.
  d = parseIn(dir.path, gltf, R"("camera": {"type": "gltf", "shape": 0},
      "shapes": [{"type": "gltf", "file": "m.gltf", "material": "d", "transform": [{"translate": [10, 0, 0]}]}]})");
  checkVec(d.camera.position, {10, 1, 5});
}

TEST_CASE("gltf cameras: errors name the JSON pointer", "[gltf][camera][errors]") {
  TempDir dir("gltf_camera_errors");
  const json gltf = gltfWith(json::parse(R"([{"camera": 0}])"),
                             json::parse(R"([{"type": "perspective", "perspective": {"yfov": 0.5, "znear": 0.1}}])"),
                             json::array());
  struct Case {
    std::string tail, pointer, message;
  };
  const std::string gltfShape = R"({"type": "gltf", "file": "m.gltf", "material": "d"})";
  const std::vector<Case> cases = {
      {R"("camera": {"type": "gltf", "shape": 0, "camera": 4}, "shapes": [)" + gltfShape + "]}", "/camera/camera",
       "places no camera 4"},
      {R"("camera": {"type": "gltf", "shape": 1}, "shapes": [)" + gltfShape + "]}", "/camera/shape",
       "shape 1 does not exist"},
      {R"("camera": {"type": "gltf", "shape": 0}, "shapes": [{"type": "sphere", "center": [0, 0, 0], "radius": 1, "material": "d"}]})",
       "/camera/shape", "not a gltf shape"},
      {R"("camera": {"type": "gltf", "shape": 0, "fov_y": 30}, "shapes": [)" + gltfShape + "]}", "/camera/fov_y",
       "unknown field 'fov_y'"},
      {R"("camera": {"type": "fisheye"}})", "/camera/type", "valid: perspective, orthographic, gltf"},
  };
  for (const Case& c : cases) {
    INFO(c.tail);
    try {
      parseIn(dir.path, gltf, c.tail);
      FAIL("no error");
    } catch (const SceneError& e) {
      CHECK(e.pointer() == c.pointer);
      CHECK_THAT(e.what(), Catch::Contains(c.message));
    }
  }
  // Validated without its assets (the server's API process): the shape reference is checked, the file
  // is left to the worker.
  ParseOptions noAssets;
  noAssets.base_dir = dir.path;
  noAssets.load_assets = false;
  const std::string head = R"({"materials": {"d": {"type": "diffuse"}}, )";
  CHECK_NOTHROW(parseScene(head + R"("camera": {"type": "gltf", "shape": 0, "camera": 7}, "shapes": [)" + gltfShape + "]}",
                           noAssets));
  CHECK_THROWS_AS(parseScene(head + R"("camera": {"type": "gltf", "shape": 2}, "shapes": [)" + gltfShape + "]}", noAssets),
                  SceneError);
}

namespace {

// The Blender scene (make_blender_lights.py), in glTF coordinates: camera at (0, 6, 6) looking at the
// origin along (0, -1, -1)/sqrt 2 with up (0, 1, -1)/sqrt 2 and right +x, 40-degree vertical field of
// view; a spot at (0, 3, 0) shining down, cones 15 and 30 degrees, 1000 W: I = 1000 / (4 pi) W/sr; a
// point light at (-2.5, 1, -2.5), 200 W: 200 / (4 pi) W/sr. The floor (y = 0) has the document's
// diffuse material of albedo 0.5; the red marker cube's top face is centred at (1.5, 0.5, -1.5).
constexpr int kW = 64, kH = 48;
const Vec3 kEye(0, 6, 6), kFwd = glm::normalize(Vec3(0, -1, -1)), kUp = glm::normalize(Vec3(0, 1, -1)), kRight(1, 0, 0);
const double kTanHalf = std::tan(glm::radians(20.0));

// The pixel (fractional) where the camera sees world point p.
Vec2 project(const Vec3& p) {
  const Vec3 v = p - kEye;
  const double z = glm::dot(v, kFwd);
  const double nx = glm::dot(v, kRight) / (z * kTanHalf * (double(kW) / kH)), ny = glm::dot(v, kUp) / (z * kTanHalf);
  return Vec2(float((nx + 1) * 0.5 * kW), float((1 - ny) * 0.5 * kH));
}

// The floor point seen at film position (px, py).
Vec3 floorAt(double px, double py) {
  const double nx = 2 * px / kW - 1, ny = 1 - 2 * py / kH;
  const Vec3 d = kFwd + float(nx * kTanHalf * double(kW) / kH) * kRight + float(ny * kTanHalf) * kUp;
  return kEye + (-kEye.y / d.y) * d;
}

// The floor's exact radiance (green channel: the red marker's own light adds only red).
double floorRadiance(const Vec3& p) {
  const double rho = 0.5;
  const Vec3 spot(0, 3, 0), point(-2.5f, 1, -2.5f);
  const double Is = 1000 / (4 * kPi), Ip = 200 / (4 * kPi);
  Vec3 d = spot - p;
  double d2 = glm::dot(d, d), cosT = d.y / std::sqrt(d2);
  const double ci = std::cos(glm::radians(15.0)), co = std::cos(glm::radians(30.0));
  const double t = std::clamp((cosT - co) / (ci - co), 0.0, 1.0);
  double E = Is * cosT / d2 * t * t;
  d = point - p;
  d2 = glm::dot(d, d);
  E += Ip * (d.y / std::sqrt(d2)) / d2;
  return rho / kPi * E;
}

double pixelReference(int x, int y) {
  double sum = 0;
  for (int j = 0; j < 8; ++j)
    for (int i = 0; i < 8; ++i) sum += floorRadiance(floorAt(x + (i + 0.5) / 8, y + (j + 0.5) / 8));
  return sum / 64;
}

std::string blenderScene(const std::string& mode) {
  return R"({"film": {"width": 64, "height": 48},
    "camera": {"type": "gltf", "shape": 0, "camera": 0},
    "render": {"mode": ")" + mode + R"(", "spp": )" + (mode == "path" ? "128" : mode == "raster" ? "64" : "16") + R"(, "max_depth": 1, "seed": 2},
    "materials": {"floor": {"type": "diffuse", "albedo": [0.5, 0.5, 0.5]}},
    "shapes": [{"type": "gltf", "file": "lights_camera.gltf", "material": "floor"}]})";
}

}  // namespace

TEST_CASE("gltf: Blender's camera, spot and point light (KHR_lights_punctual) render what they define",
          "[gltf][blender][lights][camera]") {
  ParseOptions opt;
  opt.base_dir = kBlender;
  const SceneDesc d = parseScene(blenderScene("path"), opt);
  // What the file says, through the importer: Blender's watts back from the exporter's candela.
  REQUIRE(d.lights.size() == 2);
  CHECK(d.lights[0].type == LightType::Spot);
  checkVec(d.lights[0].position, {0, 3, 0});
  checkVec(d.lights[0].direction, {0, -1, 0});
  CHECK(d.lights[0].intensity.y == Approx(1000 / (4 * kPi)).epsilon(1e-5));
  CHECK(glm::degrees(d.lights[0].inner_angle) == Approx(15).epsilon(1e-5));
  CHECK(glm::degrees(d.lights[0].outer_angle) == Approx(30).epsilon(1e-5));
  CHECK(d.lights[1].type == LightType::Point);
  checkVec(d.lights[1].position, {-2.5f, 1, -2.5f});
  CHECK(d.lights[1].intensity.y == Approx(200 / (4 * kPi)).epsilon(1e-5));
  checkVec(d.camera.position, kEye);
  checkVec(glm::normalize(d.camera.look_at - d.camera.position), kFwd);
  CHECK(d.camera.fov_y == Approx(40).epsilon(1e-5));
  CHECK(d.camera.near == Approx(0.1f));
  CHECK(d.camera.far == Approx(100.f));
  CHECK(d.warnings.empty());

  // The floor points inside the inner cone, between the cones and outside the outer one (the spot's
  // disc has radii 3 tan 15 = 0.80 and 3 tan 30 = 1.73), towards the camera from the disc's centre.
  const Vec3 probes[] = {{0, 0, 0}, {0, 0, 0.45f}, {0, 0, 1.25f}, {-1.2f, 0, 0}, {0, 0, 2.3f}, {1.0f, 0, 2.4f}};
  for (const char* mode : {"path", "raster", "whitted"}) {
    INFO("mode " << mode);
    const test::Rendered r = test::renderDoc(blenderScene(mode), kBlender, std::string("blender_lights_") + mode);
    for (const Vec3& p : probes) {
      // The 3 x 3 pixels around the probe's pixel, against their exact mean (path mode's light selection
      // among three lights leaves a few per cent of noise in a single pixel at this spp).
      const Vec2 px = project(p);
      const int x = int(px.x), y = int(px.y);
      double ref = 0, got = 0;
      for (int j = -1; j <= 1; ++j)
        for (int i = -1; i <= 1; ++i) ref += pixelReference(x + i, y + j) / 9, got += r.at(x + i, y + j).y / 9;
      INFO("floor (" << p.x << ", " << p.z << ") at pixel " << x << ", " << y << ": " << got << " vs " << ref);
      CHECK(got == Approx(ref).epsilon(0.02));
    }
    // The disc: its centre is lit by the spot (far brighter than the point light alone just outside it).
    const Vec2 c = project({0, 0, 0}), out = project({0, 0, 2.3f});
    CHECK(r.at(int(c.x), int(c.y)).y > 5 * r.at(int(out.x), int(out.y)).y);
    // The framing: the red marker's top face where the camera puts it, red on black.
    const Vec2 m = project({1.5f, 0.5f, -1.5f});
    const Color red = r.at(int(m.x), int(m.y));
    INFO("marker at pixel " << m.x << ", " << m.y << ": " << red.x << " " << red.y << " " << red.z);
    CHECK(red.x > 0.9f);
    CHECK(red.y < 0.2f * red.x);
    // Six pixels to its left is the floor (lit a little by the marker's red glow), not the marker.
    CHECK(r.at(int(m.x) - 6, int(m.y)).x < 0.5f);
  }
}
