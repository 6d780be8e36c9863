// A table of invalid scenes: each must throw a SceneError with the expected JSON pointer and kind (and
// nothing else: no crash, no other exception type).
#include <catch2/catch.hpp>

#include <string>
#include <vector>

#include "SceneTestUtil.h"

using lucent::ParseLimits;
using lucent::SceneError;
using Kind = lucent::SceneError::Kind;
using lucent::test::TempDir;

namespace {

// A document with one diffuse material "white" and the given extra top-level members.
std::string withMat(const std::string& body) {
  return R"({"materials": {"white": {"type": "diffuse"}}, )" + body + "}";
}
std::string sphereWith(const std::string& fields) {
  return withMat(R"("shapes": [{"type": "sphere", "material": "white", )" + fields + "}]");
}
std::string triWith(const std::string& fields) {
  return withMat(R"("shapes": [{"type": "mesh", "material": "white", )" + fields + "}]");
}
const std::string kTri = R"("positions": [0,0,0, 1,0,0, 0,1,0], "indices": [0,1,2])";

struct Case {
  std::string name;
  std::string json;
  std::string pointer;
  Kind kind = Kind::Invalid;
  ParseLimits limits{};
};

std::vector<Case> cases() {
  ParseLimits tinyDoc;
  tinyDoc.max_bytes = 64;
  ParseLimits oneTriangle;
  oneTriangle.max_triangles = 1;
  ParseLimits lowRes;
  lowRes.max_dimension = 512;
  return {
      // Document level.
      {"malformed JSON", R"({"film": {"width": 1,}})", "", Kind::Malformed},
      {"NaN literal is not JSON", R"({"film": {"width": NaN}})", "", Kind::Malformed},
      {"truncated document", R"({"shapes": [)", "", Kind::Malformed},
      {"document is not an object", "[1, 2, 3]", "", Kind::Invalid},
      {"unknown top-level field", R"({"flim": {}})", "/flim"},
      {"duplicate field", R"({"render": {"spp": 4, "spp": 1000000000}})", "/render/spp"},
      {"duplicate material name", R"({"materials": {"w": {"type": "diffuse"}, "w": {"type": "mirror"}}})", "/materials/w"},
      {"document over max_bytes", R"({"description": ")" + std::string(100, 'x') + "\"}", "", Kind::TooLarge, tinyDoc},
      // Film.
      {"unknown film field", R"({"film": {"width": 10, "hieght": 5}})", "/film/hieght"},
      {"width 0", R"({"film": {"width": 0}})", "/film/width"},
      {"width as a string", R"({"film": {"width": "256"}})", "/film/width"},
      {"width not an integer", R"({"film": {"width": 25.5}})", "/film/width"},
      {"width 1e6", R"({"film": {"width": 1000000}})", "/film/width", Kind::TooLarge},
      {"width over a lowered limit", R"({"film": {"width": 1024}})", "/film/width", Kind::TooLarge, lowRes},
      {"too many pixels", R"({"film": {"width": 8192, "height": 8192}})", "/film", Kind::TooLarge},
      {"film not an object", R"({"film": [256, 256]})", "/film"},
      // Render settings.
      {"spp 0", R"({"render": {"spp": 0}})", "/render/spp"},
      {"spp 1e9", R"({"render": {"spp": 1e9}})", "/render/spp", Kind::TooLarge},
      {"spp 2^63 as unsigned", R"({"render": {"spp": 18446744073709551615}})", "/render/spp", Kind::TooLarge},
      {"spp fractional", R"({"render": {"spp": 2.5}})", "/render/spp"},
      {"unknown render mode", R"({"render": {"mode": "pathtrace"}})", "/render/mode"},
      {"msaa 2", R"({"render": {"msaa": 2}})", "/render/msaa"},
      {"unknown shading", R"({"render": {"shading": "smooth"}})", "/render/shading"},
      {"unknown sampler", R"({"render": {"sampler": "halton"}})", "/render/sampler"},
      {"unknown light sampling", R"({"render": {"light_sampling": "both"}})", "/render/light_sampling"},
      {"negative seconds", R"({"render": {"seconds": -1}})", "/render/seconds"},
      {"negative seed", R"({"render": {"seed": -1}})", "/render/seed"},
      {"max_depth over the limit", R"({"render": {"max_depth": 2000}})", "/render/max_depth", Kind::TooLarge},
      {"clamp 0", R"({"render": {"clamp": 0}})", "/render/clamp"},
      {"target_error negative", R"({"render": {"target_error": -0.01}})", "/render/target_error"},
      {"cull_backfaces as 1", R"({"render": {"cull_backfaces": 1}})", "/render/cull_backfaces"},
      {"unknown render field", R"({"render": {"sps": 4}})", "/render/sps"},
      // Camera.
      {"fov_y 180", R"({"camera": {"fov_y": 180}})", "/camera/fov_y"},
      {"fov_y 0", R"({"camera": {"fov_y": 0}})", "/camera/fov_y"},
      {"fov_y on an orthographic camera", R"({"camera": {"type": "orthographic", "fov_y": 40}})", "/camera/fov_y"},
      {"orthographic height 0", R"({"camera": {"type": "orthographic", "height": 0}})", "/camera/height"},
      {"unknown camera type", R"({"camera": {"type": "fisheye"}})", "/camera/type"},
      {"near 0", R"({"camera": {"near": 0}})", "/camera/near"},
      {"far below near", R"({"camera": {"near": 1, "far": 0.5}})", "/camera/far"},
      {"zero up vector", R"({"camera": {"up": [0, 0, 0]}})", "/camera/up"},
      {"up parallel to the view", R"({"camera": {"position": [0,0,0], "look_at": [0,5,0], "up": [0,1,0]}})", "/camera/up"},
      {"look_at equals position", R"({"camera": {"position": [1,2,3], "look_at": [1,2,3]}})", "/camera/look_at"},
      {"position with 2 components", R"({"camera": {"position": [1,2]}})", "/camera/position"},
      {"position overflows float", R"({"camera": {"position": [0, 1e39, 0]}})", "/camera/position/1"},
      // Materials.
      {"materials as an array", R"({"materials": []})", "/materials"},
      {"unknown material type", R"({"materials": {"m": {"type": "lambert"}}})", "/materials/m/type"},
      {"material without type", R"({"materials": {"m": {"albedo": [1,1,1]}}})", "/materials/m/type"},
      {"albedo component above 1", R"({"materials": {"white": {"type": "diffuse", "albedo": [0.5, 1.5, 0.5]}}})",
       "/materials/white/albedo/1"},
      {"albedo with 2 components", R"({"materials": {"white": {"type": "diffuse", "albedo": [0.5, 0.5]}}})",
       "/materials/white/albedo"},
      {"albedo as a string", R"({"materials": {"white": {"type": "diffuse", "albedo": "white"}}})", "/materials/white/albedo"},
      {"pointer escapes '/' and '~'", R"({"materials": {"a/b~c": {"type": "diffuse", "albedo": [2, 0, 0]}}})",
       "/materials/a~1b~0c/albedo/0"},
      {"roughness 1.5", R"({"materials": {"m": {"type": "microfacet", "roughness": 1.5}}})", "/materials/m/roughness"},
      {"metallic -0.1", R"({"materials": {"m": {"type": "microfacet", "metallic": -0.1}}})", "/materials/m/metallic"},
      {"microfacet ior below 1", R"({"materials": {"m": {"type": "microfacet", "ior": 0.9}}})", "/materials/m/ior"},
      {"transmission 1.2", R"({"materials": {"m": {"type": "microfacet", "transmission": 1.2}}})", "/materials/m/transmission"},
      {"clearcoat as a string", R"({"materials": {"m": {"type": "microfacet", "clearcoat": "yes"}}})", "/materials/m/clearcoat"},
      {"clearcoat_roughness -1", R"({"materials": {"m": {"type": "microfacet", "clearcoat_roughness": -1}}})",
       "/materials/m/clearcoat_roughness"},
      {"specular 2", R"({"materials": {"m": {"type": "microfacet", "specular": 2}}})", "/materials/m/specular"},
      {"negative specular_color", R"({"materials": {"m": {"type": "microfacet", "specular_color": [1, -1, 1]}}})",
       "/materials/m/specular_color/1"},
      {"transmission on a diffuse", R"({"materials": {"m": {"type": "diffuse", "transmission": 0.5}}})",
       "/materials/m/transmission"},
      {"ior 0", R"({"materials": {"g": {"type": "dielectric", "ior": 0}}})", "/materials/g/ior"},
      {"albedo on a dielectric", R"({"materials": {"g": {"type": "dielectric", "albedo": [1,1,1]}}})", "/materials/g/albedo"},
      {"negative emission", R"({"materials": {"l": {"type": "diffuse", "emission": [1, 1, -1]}}})", "/materials/l/emission/2"},
      {"two_sided as a string", R"({"materials": {"l": {"type": "diffuse", "emission": [1, 1, 1], "two_sided": "yes"}}})",
       "/materials/l/two_sided"},
      {"two_sided as a number", R"({"materials": {"l": {"type": "phong", "two_sided": 1}}})", "/materials/l/two_sided"},
      {"two_sided misspelt", R"({"materials": {"l": {"type": "diffuse", "twosided": true}}})", "/materials/l/twosided"},
      {"negative shininess", R"({"materials": {"p": {"type": "phong", "shininess": -1}}})", "/materials/p/shininess"},
      {"ks above 1", R"({"materials": {"p": {"type": "phong", "ks": [0, 0, 1.1]}}})", "/materials/p/ks/2"},
      {"checker scale 0", R"({"materials": {"t": {"type": "diffuse", "albedo": {"checker": {"scale": 0}}}}})",
       "/materials/t/albedo/checker/scale"},
      {"unknown checker field", R"({"materials": {"t": {"type": "diffuse", "albedo": {"checker": {"size": 2}}}}})",
       "/materials/t/albedo/checker/size"},
      {"unknown texture filter", R"({"materials": {"t": {"type": "diffuse", "albedo": {"checker": {}, "filter": "linear"}}}})",
       "/materials/t/albedo/filter"},
      {"texture with file and checker", R"({"materials": {"t": {"type": "diffuse", "albedo": {"file": "tex.png", "checker": {}}}}})",
       "/materials/t/albedo"},
      {"texture with neither", R"({"materials": {"t": {"type": "diffuse", "albedo": {"filter": "nearest"}}}})", "/materials/t/albedo"},
      {"texture path escaping the folder", R"({"materials": {"t": {"type": "diffuse", "albedo": {"file": "../x.png"}}}})",
       "/materials/t/albedo/file"},
      {"texture path escaping after a detour", R"({"materials": {"t": {"type": "diffuse", "albedo": {"file": "sub/../../x.png"}}}})",
       "/materials/t/albedo/file"},
      {"absolute texture path", R"({"materials": {"t": {"type": "diffuse", "albedo": {"file": "/etc/passwd"}}}})",
       "/materials/t/albedo/file"},
      {"missing texture file", R"({"materials": {"t": {"type": "diffuse", "albedo": {"file": "nope.png"}}}})",
       "/materials/t/albedo/file"},
      {"empty texture path", R"({"materials": {"t": {"type": "diffuse", "albedo": {"file": ""}}}})", "/materials/t/albedo/file"},
      // Shapes.
      {"shapes as an object", withMat(R"("shapes": {})"), "/shapes"},
      {"shape without type", withMat(R"("shapes": [{"material": "white"}])"), "/shapes/0/type"},
      {"unknown shape type", withMat(R"("shapes": [{"type": "cube", "material": "white"}])"), "/shapes/0/type"},
      {"negative radius", sphereWith(R"("center": [0,0,0], "radius": -1)"), "/shapes/0/radius"},
      // (A zero radius and a zero-length normal are valid: skipped/ignored and counted, parse_valid_test.)
      {"tiny negative radius", sphereWith(R"("center": [0,0,0], "radius": -1e-30)"), "/shapes/0/radius"},
      {"radius 1e400", sphereWith(R"("center": [0,0,0], "radius": 1e400)"), "/shapes/0/radius"},
      {"center component -1e400", sphereWith(R"("center": [0, -1e400, 0], "radius": 1)"), "/shapes/0/center/1"},
      {"center beyond the coordinate limit", sphereWith(R"("center": [1e20, 0, 0], "radius": 1)"), "/shapes/0/center/0"},
      {"unknown material reference", withMat(R"("shapes": [{"type": "sphere", "center": [0,0,0], "radius": 1, "material": "red"}])"),
       "/shapes/0/material"},
      {"missing material field", withMat(R"("shapes": [{"type": "sphere", "center": [0,0,0], "radius": 1}])"), "/shapes/0/material"},
      {"material given as a number", withMat(R"("shapes": [{"type": "sphere", "center": [0,0,0], "radius": 1, "material": 0}])"),
       "/shapes/0/material"},
      {"unknown field on a sphere", sphereWith(R"("center": [0,0,0], "radius": 1, "subdivide": 2)"), "/shapes/0/subdivide"},
      {"radius on a mesh", triWith(kTri + R"(, "radius": 1)"), "/shapes/0/radius"},
      {"index out of range", triWith(R"("positions": [0,0,0, 1,0,0, 0,1,0], "indices": [0,1,9])"), "/shapes/0/indices/2"},
      {"negative index", triWith(R"("positions": [0,0,0, 1,0,0, 0,1,0], "indices": [-1,1,2])"), "/shapes/0/indices/0"},
      {"fractional index", triWith(R"("positions": [0,0,0, 1,0,0, 0,1,0], "indices": [0,1.5,2])"), "/shapes/0/indices/1"},
      {"indices not a multiple of 3", triWith(R"("positions": [0,0,0, 1,0,0, 0,1,0], "indices": [0,1])"), "/shapes/0/indices"},
      {"no triangles", triWith(R"("positions": [], "indices": [])"), "/shapes/0/indices"},
      {"positions not a multiple of 3", triWith(R"("positions": [0,0,0, 1,0,0, 0,1], "indices": [0,1,2])"), "/shapes/0/positions"},
      {"position given as a string", triWith(R"("positions": [0,0,0, 1,"0",0, 0,1,0], "indices": [0,1,2])"), "/shapes/0/positions/4"},
      {"position 1e400", triWith(R"("positions": [0,0,0, 1,0,0, 0,1e400,0], "indices": [0,1,2])"), "/shapes/0/positions/7"},
      {"missing positions", triWith(R"("indices": [0,1,2])"), "/shapes/0/positions"},
      {"normals count mismatch", triWith(kTri + R"(, "normals": [0,0,1, 0,0,1])"), "/shapes/0/normals"},
      {"uvs count mismatch", triWith(kTri + R"(, "uvs": [0,0, 1,0, 0,1, 1,1])"), "/shapes/0/uvs"},
      {"subdivide over the limit", triWith(kTri + R"(, "subdivide": 7)"), "/shapes/0/subdivide", Kind::TooLarge},
      {"subdivide negative", triWith(kTri + R"(, "subdivide": -1)"), "/shapes/0/subdivide"},
      {"simplify 0", triWith(kTri + R"(, "simplify": 0)"), "/shapes/0/simplify"},
      {"simplify above 1", triWith(kTri + R"(, "simplify": 1.5)"), "/shapes/0/simplify"},
      {"triangle limit", triWith(R"("positions": [0,0,0, 1,0,0, 0,1,0], "indices": [0,1,2, 0,2,1])"), "/shapes/0/indices",
       Kind::TooLarge, oneTriangle},
      {"triangle limit over two shapes",
       withMat(R"("shapes": [{"type": "mesh", "material": "white", )" + kTri + R"(}, {"type": "mesh", "material": "white", )" +
               kTri + "}]"),
       "/shapes/1/indices", Kind::TooLarge, oneTriangle},
      {"transform not a list", triWith(kTri + R"(, "transform": {"translate": [1,0,0]})"), "/shapes/0/transform"},
      {"unknown transform step", triWith(kTri + R"(, "transform": [{"shear": [1,0,0]}])"), "/shapes/0/transform/0/shear"},
      {"transform step with two ops", triWith(kTri + R"(, "transform": [{"translate": [1,0,0], "scale": [1,1,1]}])"),
       "/shapes/0/transform/0"},
      {"rotation about a zero axis", triWith(kTri + R"(, "transform": [{"rotate": {"axis": [0,0,0], "degrees": 30}}])"),
       "/shapes/0/transform/0/rotate/axis"},
      {"rotation without degrees", triWith(kTri + R"(, "transform": [{"rotate": {"axis": [0,1,0]}}])"),
       "/shapes/0/transform/0/rotate/degrees"},
      {"scale with a zero", triWith(kTri + R"(, "transform": [{"scale": [1,0,1]}])"), "/shapes/0/transform/0/scale/1"},
      {"matrix with 15 numbers", triWith(kTri + R"(, "transform": [{"matrix": [1,0,0,0, 0,1,0,0, 0,0,1,0, 0,0,0]}])"),
       "/shapes/0/transform/0/matrix"},
      {"projective matrix", triWith(kTri + R"(, "transform": [{"matrix": [1,0,0,0, 0,1,0,0, 0,0,1,0, 0,0,1,1]}])"),
       "/shapes/0/transform/0/matrix"},
      {"singular matrix", triWith(kTri + R"(, "transform": [{"matrix": [1,0,0,0, 0,0,0,0, 0,0,1,0, 0,0,0,1]}])"),
       "/shapes/0/transform/0/matrix"},
      {"transform moving vertices past the limit", triWith(kTri + R"(, "transform": [{"scale": [1e14,1e14,1e14]}, {"scale": [100,100,100]}])"),
       "/shapes/0/transform"},
      {"non-uniform scale on a sphere", sphereWith(R"("center": [0,0,0], "radius": 1, "transform": [{"scale": [1,2,1]}])"),
       "/shapes/0/transform"},
      {"shear on a sphere", sphereWith(R"("center": [0,0,0], "radius": 1, "transform": [{"matrix": [1,0.5,0,0, 0,1,0,0, 0,0,1,0, 0,0,0,1]}])"),
       "/shapes/0/transform"},
      {"absolute OBJ path", withMat(R"("shapes": [{"type": "obj", "file": "/etc/passwd", "material": "white"}])"), "/shapes/0/file"},
      {"OBJ path escaping", withMat(R"("shapes": [{"type": "obj", "file": "../../etc/passwd", "material": "white"}])"), "/shapes/0/file"},
      {"missing OBJ file", withMat(R"("shapes": [{"type": "obj", "file": "nope.obj", "material": "white"}])"), "/shapes/0/file"},
      {"OBJ without fallback material", withMat(R"("shapes": [{"type": "obj", "file": "tex.png"}])"), "/shapes/0/material"},
      {"curve width 0", withMat(R"("shapes": [{"type": "curve", "control_points": [0,0,0, 1,1,0], "width": 0, "material": "white"}])"),
       "/shapes/0/width"},
      {"curve with one control point", withMat(R"("shapes": [{"type": "curve", "control_points": [0,0,0], "width": 0.1, "material": "white"}])"),
       "/shapes/0/control_points"},
      {"curve segments 0", withMat(R"("shapes": [{"type": "curve", "control_points": [0,0,0, 1,1,0], "width": 0.1, "segments": 0, "material": "white"}])"),
       "/shapes/0/segments"},
      // Lights.
      {"lights as an object", R"({"lights": {}})", "/lights"},
      {"unknown light type", R"({"lights": [{"type": "area"}]})", "/lights/0/type"},
      {"spot without direction", R"({"lights": [{"type": "spot", "position": [0,1,0], "intensity": [1,1,1]}]})", "/lights/0/direction"},
      {"spot outer angle above 90", R"({"lights": [{"type": "spot", "position": [0,1,0], "direction": [0,-1,0], "intensity": [1,1,1], "outer_angle": 91}]})", "/lights/0/outer_angle"},
      {"spot outer angle 0", R"({"lights": [{"type": "spot", "position": [0,1,0], "direction": [0,-1,0], "intensity": [1,1,1], "outer_angle": 0}]})", "/lights/0/outer_angle"},
      {"spot inner angle above outer", R"({"lights": [{"type": "spot", "position": [0,1,0], "direction": [0,-1,0], "intensity": [1,1,1], "inner_angle": 30, "outer_angle": 20}]})", "/lights/0/inner_angle"},
      {"spot negative inner angle", R"({"lights": [{"type": "spot", "position": [0,1,0], "direction": [0,-1,0], "intensity": [1,1,1], "inner_angle": -1}]})", "/lights/0/inner_angle"},
      {"irradiance on a spot", R"({"lights": [{"type": "spot", "position": [0,1,0], "direction": [0,-1,0], "intensity": [1,1,1], "irradiance": [1,1,1]}]})", "/lights/0/irradiance"},
      {"gltf camera without shape", R"({"camera": {"type": "gltf"}})", "/camera/shape"},
      {"gltf camera of a missing shape", R"({"camera": {"type": "gltf", "shape": 0}})", "/camera/shape"},
      {"gltf camera index negative", R"({"camera": {"type": "gltf", "shape": 0, "camera": -1}})", "/camera/camera"},
      {"negative intensity", R"({"lights": [{"type": "point", "position": [0,1,0], "intensity": [-1, 0, 0]}]})", "/lights/0/intensity/0"},
      {"point light without intensity", R"({"lights": [{"type": "point", "position": [0,1,0]}]})", "/lights/0/intensity"},
      {"zero direction", R"({"lights": [{"type": "directional", "direction": [0,0,0], "irradiance": [1,1,1]}]})", "/lights/0/direction"},
      {"negative light radius", R"({"lights": [{"type": "point", "position": [0,1,0], "intensity": [1,1,1], "radius": -1}]})",
       "/lights/0/radius"},
      {"shadows as a string", R"({"lights": [{"type": "point", "position": [0,1,0], "intensity": [1,1,1], "shadows": "no"}]})",
       "/lights/0/shadows"},
      {"radius on an environment light", R"({"lights": [{"type": "environment", "radiance": [1,1,1], "radius": 1}]})", "/lights/0/radius"},
      {"two environment lights",
       R"({"lights": [{"type": "environment", "radiance": [1,1,1]}, {"type": "environment", "radiance": [1,1,1]}]})", "/lights/1"},
      {"negative radiance", R"({"lights": [{"type": "environment", "radiance": [1,-1,1]}]})", "/lights/0/radiance/1"},
  };
}

}  // namespace

TEST_CASE("invalid scenes are rejected with the pointer and kind of the bad value", "[scene][errors]") {
  TempDir dir;
  const auto root = dir.path() / "root";
  dir.write("root/tex.png", "not really a png: the parser only checks that the file exists");
  dir.write("x.png", "outside the root");
  const auto table = cases();
  REQUIRE(table.size() >= 30);
  for (const auto& c : table) {
    INFO("case: " << c.name << "\n  json: " << c.json);
    bool threw = false;
    try {
      (void)lucent::test::parseIn(c.json, root, true, c.limits);
    } catch (const SceneError& e) {
      threw = true;
      INFO("message: " << e.what());
      CHECK(e.pointer() == c.pointer);
      CHECK(static_cast<int>(e.kind()) == static_cast<int>(c.kind));
      CHECK(std::string(e.what()).size() > 10);
    }
    CHECK(threw);
  }
}

TEST_CASE("unknown-field and enum errors list the valid names", "[scene][errors]") {
  TempDir dir;
  try {
    (void)lucent::test::parseIn(R"({"film": {"widht": 3}})", dir.path());
    FAIL("no error");
  } catch (const SceneError& e) {
    CHECK(std::string(e.what()).find("width, height") != std::string::npos);
  }
  try {
    (void)lucent::test::parseIn(R"({"render": {"mode": "pbr"}})", dir.path());
    FAIL("no error");
  } catch (const SceneError& e) {
    CHECK(std::string(e.what()).find("path, whitted, raster, auto") != std::string::npos);
  }
}

TEST_CASE("malformed JSON reports the byte offset", "[scene][errors]") {
  try {
    (void)lucent::test::parseIn("{\"film\": {\"width\": 1,,}}", {});
    FAIL("no error");
  } catch (const SceneError& e) {
    CHECK(e.kind() == Kind::Malformed);
    CHECK(e.pointer().empty());
    CHECK(std::string(e.what()).find("byte 22") != std::string::npos);
  }
}

TEST_CASE("deep nesting is refused before the DOM grows, without crashing", "[scene][errors]") {
  // 100k '[' within the byte limit: refused at the depth limit, not by running out of stack.
  const std::string deep(100000, '[');
  try {
    (void)lucent::test::parseIn(deep, {});
    FAIL("no error");
  } catch (const SceneError& e) {
    CHECK(e.kind() == Kind::Malformed);
    CHECK(std::string(e.what()).find("deeper than 64") != std::string::npos);
  }
  // Exactly at the limit the JSON is accepted (and then rejected as a scene), one deeper it is not.
  auto nested = [](int arrays) {
    return R"({"description": )" + std::string(std::size_t(arrays), '[') + std::string(std::size_t(arrays), ']') + "}";
  };
  try {
    (void)lucent::test::parseIn(nested(63), {});  // object + 63 arrays = 64 levels
    FAIL("no error");
  } catch (const SceneError& e) {
    CHECK(e.kind() == Kind::Invalid);
    CHECK(e.pointer() == "/description");
  }
  try {
    (void)lucent::test::parseIn(nested(64), {});
    FAIL("no error");
  } catch (const SceneError& e) {
    CHECK(e.kind() == Kind::Malformed);
  }
}

TEST_CASE("a symbolic link out of the scene folder is rejected", "[scene][errors]") {
  TempDir dir;
  const auto root = dir.path() / "root";
  dir.write("secret/passwd.png", "secret");
  dir.write("root/ok.png", "inside");
  std::filesystem::create_symlink(dir.path() / "secret" / "passwd.png", root / "link.png");
  std::filesystem::create_directory_symlink(dir.path() / "secret", root / "linkdir");
  std::filesystem::create_symlink(dir.path() / "does-not-exist.png", root / "dangling.png");
  std::filesystem::create_symlink(root / "ok.png", root / "inner-link.png");
  auto doc = [](const std::string& file) {
    return R"({"materials": {"t": {"type": "diffuse", "albedo": {"file": ")" + file + R"("}}}})";
  };
  for (const std::string file : {"link.png", "linkdir/passwd.png", "dangling.png"}) {
    for (bool load : {true, false}) {
      INFO(file << " load_assets=" << load);
      try {
        (void)lucent::test::parseIn(doc(file), root, load);
        FAIL("no error");
      } catch (const SceneError& e) {
        CHECK(e.pointer() == "/materials/t/albedo/file");
      }
    }
  }
  // A link that stays inside the folder is fine; the resolved path is the link's target.
  const auto desc = lucent::test::parseIn(doc("inner-link.png"), root);
  CHECK(desc.materials.at(0).albedo.file == std::filesystem::weakly_canonical(root / "ok.png"));
}

TEST_CASE("file references without an asset folder are rejected", "[scene][errors]") {
  try {
    (void)lucent::test::parseIn(R"({"materials": {"t": {"type": "diffuse", "albedo": {"file": "a.png"}}}})", {});
    FAIL("no error");
  } catch (const SceneError& e) {
    CHECK(e.pointer() == "/materials/t/albedo/file");
  }
}

TEST_CASE("more than kMaxTextures distinct texture files is TooLarge", "[scene][errors]") {
  TempDir dir;
  std::string materials;
  const int n = lucent::limits::kMaxTextures + 1;
  // Appends one material `m<i>` whose albedo is the texture file `t<file>.png`.
  auto add = [](std::string& out, int i, int file) {
    if (i) out += ", ";
    out += "\"m";
    out += std::to_string(i);
    out += "\": {\"type\": \"diffuse\", \"albedo\": {\"file\": \"t";
    out += std::to_string(file);
    out += ".png\"}}";
  };
  for (int i = 0; i < n; ++i) {
    std::string name = "t";
    name += std::to_string(i);
    name += ".png";
    dir.write(name, "x");
    add(materials, i, i);
  }
  try {
    (void)lucent::test::parseIn("{\"materials\": {" + materials + "}}", dir.path());
    FAIL("no error");
  } catch (const SceneError& e) {
    CHECK(e.kind() == Kind::TooLarge);
    CHECK(e.pointer().rfind("/materials/m", 0) == 0);
    CHECK(e.pointer().size() > std::string("/materials/m/albedo/file").size());
  }
  // The same file used by every material counts once.
  std::string shared;
  for (int i = 0; i < n; ++i) add(shared, i, 0);
  CHECK_NOTHROW(lucent::test::parseIn("{\"materials\": {" + shared + "}}", dir.path()));
}
