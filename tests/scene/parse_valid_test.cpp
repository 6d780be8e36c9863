// Valid documents: defaults, every field read into SceneDesc, extensions, round trips.
#include <catch2/catch.hpp>

#include <nlohmann/json.hpp>

#include "SceneTestUtil.h"

using namespace lucent;
using lucent::test::parseIn;
using lucent::test::TempDir;

TEST_CASE("an empty document gives the SceneDesc defaults", "[scene]") {
  const SceneDesc d = parseIn("{}", {});
  const SceneDesc def;
  CHECK(d.film.width == 256);
  CHECK(d.film.height == 256);
  CHECK(d.render.mode == RenderMode::Path);
  CHECK(d.render.spp == 64);
  CHECK(d.render.max_depth == 8);
  CHECK(d.render.seed == 0);
  CHECK(d.render.msaa == 1);
  CHECK(d.render.shading == ShadingFrequency::Phong);
  CHECK(d.render.sampler == SamplerType::Sobol);
  CHECK(!d.render.seconds);
  CHECK(!d.render.target_error);
  CHECK(d.camera.near == Approx(0.01f));
  CHECK(d.camera.far == Approx(10000.f));
  CHECK(d.camera.fov_y == def.camera.fov_y);
  CHECK(d.shapes.empty());
  CHECK(d.lights.empty());
}

TEST_CASE("the CONTRACT example parses into the expected SceneDesc", "[scene]") {
  const char* doc = R"({
    "film":   {"width": 320, "height": 200},
    "camera": {"type": "perspective", "position": [0,1,4], "look_at": [0,1,0], "up": [0,1,0],
               "fov_y": 40, "near": 0.01, "far": 1000},
    "render": {"mode": "path", "spp": 64, "max_depth": 8, "seed": 0},
    "materials": {
      "white": {"type": "diffuse", "albedo": [0.8, 0.8, 0.8]},
      "lamp":  {"type": "diffuse", "albedo": [0, 0, 0], "emission": [10, 10, 10]}
    },
    "shapes": [
      {"type": "mesh", "positions": [0,0,0, 1,0,0, 0,1,0], "indices": [0,1,2], "material": "white"},
      {"type": "sphere", "center": [0,1,0], "radius": 1, "material": "lamp"}
    ],
    "lights": [{"type": "point", "position": [0,5,0], "intensity": [50,50,50]}]
  })";
  const SceneDesc d = parseIn(doc, {});
  CHECK(d.film.width == 320);
  CHECK(d.film.height == 200);
  CHECK(d.camera.far == 1000.f);
  REQUIRE(d.materials.size() == 2);
  REQUIRE(d.shapes.size() == 2);
  const auto& mesh = d.shapes[0];
  CHECK(mesh.type == ShapeType::Mesh);
  CHECK(mesh.pointer == "/shapes/0");
  CHECK(d.materials.at(std::size_t(mesh.material)).name == "white");
  CHECK(mesh.mesh.positions.size() == 3);
  CHECK(mesh.mesh.indices == std::vector<std::uint32_t>{0, 1, 2});
  CHECK(mesh.mesh.positions[1] == Vec3(1, 0, 0));
  const auto& sphere = d.shapes[1];
  CHECK(sphere.type == ShapeType::Sphere);
  CHECK(sphere.pointer == "/shapes/1");
  CHECK(sphere.center == Vec3(0, 1, 0));
  CHECK(sphere.radius == 1.f);
  CHECK(d.materials.at(std::size_t(sphere.material)).isEmissive());
  CHECK(d.materials.at(std::size_t(sphere.material)).emission == Color(10.f));
  REQUIRE(d.lights.size() == 1);
  CHECK(d.lights[0].type == LightType::Point);
  CHECK(d.lights[0].intensity == Color(50.f));
  CHECK(d.lights[0].shadows);
  CHECK(d.triangleCount() == 1);
}

TEST_CASE("every material type and its parameters", "[scene]") {
  const char* doc = R"({"materials": {
    "d": {"type": "diffuse", "albedo": [0.1, 0.2, 0.3]},
    "p": {"type": "phong", "kd": [0.5, 0.4, 0.3], "ks": [0.2, 0.2, 0.2], "shininess": 100},
    "m": {"type": "mirror", "albedo": [0.9, 0.9, 0.9]},
    "g": {"type": "dielectric", "ior": 1.33},
    "r": {"type": "microfacet", "albedo": [1, 0.8, 0.3], "roughness": 0.3, "metallic": 1, "emission": [0, 0, 0.5],
          "two_sided": true},
    "c": {"type": "diffuse", "albedo": {"checker": {"scale": 4, "a": [0.1, 0.1, 0.1], "b": [0.9, 0.9, 0.9]}, "filter": "trilinear"}},
    "x": {"type": "microfacet", "ior": 1.45, "specular": 0.7, "specular_color": [1.2, 1, 0.8], "transmission": 0.5,
          "clearcoat": 1, "clearcoat_roughness": 0.1}
  }})";
  const SceneDesc d = parseIn(doc, {});
  REQUIRE(d.materials.size() == 7);
  auto get = [&](const std::string& name) -> const MaterialDesc& {
    for (const auto& m : d.materials)
      if (m.name == name) return m;
    FAIL("no material " << name);
    return d.materials[0];
  };
  CHECK(get("d").type == MaterialType::Diffuse);
  CHECK(get("d").albedo.kind == ColorDesc::Kind::Constant);
  CHECK(get("d").albedo.value == Color(0.1f, 0.2f, 0.3f));
  CHECK(get("p").type == MaterialType::Phong);
  CHECK(get("p").kd.value == Color(0.5f, 0.4f, 0.3f));
  CHECK(get("p").ks == Color(0.2f));
  CHECK(get("p").shininess == 100.f);
  CHECK(get("m").type == MaterialType::Mirror);
  CHECK(get("g").type == MaterialType::Dielectric);
  CHECK(get("g").ior == Approx(1.33f));
  CHECK(get("r").type == MaterialType::Microfacet);
  CHECK(get("r").roughness == Approx(0.3f));
  CHECK(get("r").metallic == 1.f);
  CHECK(get("r").isEmissive());
  // The glTF extensions' parameters (issue 28), and their defaults.
  CHECK(get("x").ior == Approx(1.45f));
  CHECK(get("x").specular == Approx(0.7f));
  CHECK(get("x").specular_color == Color(1.2f, 1.f, 0.8f));
  CHECK(get("x").transmission == 0.5f);
  CHECK(get("x").clearcoat == 1.f);
  CHECK(get("x").clearcoat_roughness == Approx(0.1f));
  CHECK(get("r").ior == 1.5f);
  CHECK(get("r").specular == 1.f);
  CHECK(get("r").transmission == 0.f);
  CHECK(get("r").clearcoat == 0.f);
  // Emission is one-sided unless the material says otherwise (CONTRACT §2).
  CHECK(get("r").two_sided);
  CHECK_FALSE(get("d").two_sided);
  CHECK_FALSE(get("p").two_sided);
  const auto& c = get("c").albedo;
  CHECK(c.kind == ColorDesc::Kind::Checker);
  CHECK(c.isTexture());
  CHECK(c.checker_scale == 4.f);
  CHECK(c.checker_a == Color(0.1f));
  CHECK(c.checker_b == Color(0.9f));
  CHECK(c.filter == TextureFilter::Trilinear);
}

TEST_CASE("render settings extensions and integral floats", "[scene]") {
  const char* doc = R"({"render": {"mode": "raster", "spp": 16.0, "max_depth": 3, "seed": 18446744073709551615,
    "seconds": 2.5, "target_error": 0.01, "msaa": 16, "shading": "gouraud", "sampler": "independent",
    "light_sampling": "light", "rr_depth": 5, "clamp": 10, "cull_backfaces": true, "shadow_map_size": 512,
    "plan": "full"}})";
  const RenderSettings r = parseIn(doc, {}).render;
  CHECK(r.mode == RenderMode::Raster);
  CHECK(r.spp == 16);
  CHECK(r.max_depth == 3);
  CHECK(r.seed == 18446744073709551615ull);
  CHECK(*r.seconds == 2.5);
  CHECK(*r.target_error == 0.01);
  CHECK(r.msaa == 16);
  CHECK(r.shading == ShadingFrequency::Gouraud);
  CHECK(r.sampler == SamplerType::Independent);
  CHECK(r.light_sampling == LightStrategy::Light);
  CHECK(r.rr_depth == 5);
  CHECK(*r.clamp == 10.f);
  CHECK(r.cull_backfaces);
  CHECK(r.shadow_map_size == 512);
  CHECK(r.plan == PlanMode::Full);
  CHECK(parseIn(R"({"render": {"mode": "auto"}})", {}).render.mode == RenderMode::Auto);
}

TEST_CASE("renderSettingsToJson round-trips through the parser", "[scene]") {
  RenderSettings r;
  r.mode = RenderMode::Whitted;
  r.spp = 1234;
  r.max_depth = 17;
  r.seed = 99;
  r.seconds = 3.25;
  r.msaa = 4;
  r.shading = ShadingFrequency::Flat;
  r.light_sampling = LightStrategy::Bsdf;
  r.rr_depth = 0;
  r.clamp = 7.5f;
  r.cull_backfaces = true;
  r.shadow_map_size = 2048;
  r.plan = PlanMode::Full;
  const std::string json = renderSettingsToJson(r);
  const RenderSettings back = parseIn(R"({"render": )" + json + "}", {}).render;
  CHECK(back.mode == r.mode);
  CHECK(back.spp == r.spp);
  CHECK(back.max_depth == r.max_depth);
  CHECK(back.seed == r.seed);
  CHECK(*back.seconds == *r.seconds);
  CHECK(!back.target_error);
  CHECK(back.msaa == r.msaa);
  CHECK(back.shading == r.shading);
  CHECK(back.sampler == r.sampler);
  CHECK(back.light_sampling == r.light_sampling);
  CHECK(back.rr_depth == r.rr_depth);
  CHECK(*back.clamp == *r.clamp);
  CHECK(back.cull_backfaces == r.cull_backfaces);
  CHECK(back.shadow_map_size == r.shadow_map_size);
  CHECK(back.plan == r.plan);
  // The defaults round-trip too, and the output names every field.
  const std::string defaults = renderSettingsToJson(RenderSettings{});
  CHECK(nlohmann::json::parse(defaults).size() == 12);
  CHECK(parseIn(R"({"render": )" + defaults + "}", {}).render.spp == 64);
}

TEST_CASE("parseRenderMode and renderModeName", "[scene]") {
  for (auto m : {RenderMode::Path, RenderMode::Whitted, RenderMode::Raster, RenderMode::Auto})
    CHECK(parseRenderMode(renderModeName(m)) == m);
  CHECK(renderModeName(RenderMode::Whitted) == "whitted");
  try {
    (void)parseRenderMode("Path");
    FAIL("no error");
  } catch (const SceneError& e) {
    CHECK(e.pointer() == "/render/mode");
    CHECK(e.kind() == SceneError::Kind::Invalid);
  }
}

TEST_CASE("camera variants and light types", "[scene]") {
  const SceneDesc d = parseIn(R"({
    "camera": {"type": "orthographic", "position": [0, 0, 5], "look_at": [0, 0, 0], "height": 3, "near": 0.5, "far": 50},
    "lights": [
      {"type": "point", "position": [1, 2, 3], "intensity": [1, 2, 3], "radius": 0.25, "shadows": false},
      {"type": "directional", "direction": [0, -2, 0], "irradiance": [3, 3, 3], "radius": 0.1},
      {"type": "environment", "radiance": [0.5, 0.5, 0.5]}
    ]})",
                               {});
  CHECK(d.camera.type == CameraType::Orthographic);
  CHECK(d.camera.height == 3.f);
  CHECK(d.camera.near == 0.5f);
  REQUIRE(d.lights.size() == 3);
  CHECK(d.lights[0].radius == 0.25f);
  CHECK(!d.lights[0].shadows);
  CHECK(d.lights[1].type == LightType::Directional);
  CHECK(d.lights[1].direction == Vec3(0, -1, 0));  // normalized
  CHECK(d.lights[1].radius == Approx(0.1f));
  CHECK(d.lights[2].type == LightType::Environment);
  CHECK(d.lights[2].radiance == Color(0.5f));
}

TEST_CASE("spot light: fields, defaults, degrees to radians, a normalized axis", "[scene]") {
  const SceneDesc d = parseIn(R"({"lights": [
      {"type": "spot", "position": [1, 2, 3], "direction": [0, -3, 0], "intensity": [4, 5, 6], "inner_angle": 10,
       "outer_angle": 30, "radius": 0.5, "shadows": false},
      {"type": "spot", "position": [0, 0, 0], "direction": [1, 0, 0], "intensity": [1, 1, 1]}]})",
                              {});
  REQUIRE(d.lights.size() == 2);
  const LightDesc& s = d.lights[0];
  CHECK(s.type == LightType::Spot);
  CHECK(s.position == Vec3(1, 2, 3));
  CHECK(s.direction == Vec3(0, -1, 0));
  CHECK(s.intensity == Color(4, 5, 6));
  CHECK(s.inner_angle == Approx(glm::radians(10.f)));
  CHECK(s.outer_angle == Approx(glm::radians(30.f)));
  CHECK(s.radius == 0.5f);
  CHECK(!s.shadows);
  CHECK(d.lights[1].inner_angle == 0.f);  // the extension's defaults: 0 and pi/4
  CHECK(d.lights[1].outer_angle == Approx(glm::radians(45.f)));
}

TEST_CASE("texture files resolve inside the base folder", "[scene]") {
  TempDir dir;
  dir.write("tex/wood.png", "x");
  const char* doc = R"({"materials": {"t": {"type": "diffuse", "albedo": {"file": "tex/../tex/wood.png", "filter": "nearest"}}}})";
  const SceneDesc d = parseIn(doc, dir.path());
  const auto& c = d.materials.at(0).albedo;
  CHECK(c.kind == ColorDesc::Kind::Image);
  CHECK(c.filter == TextureFilter::Nearest);
  CHECK(c.file.is_absolute());
  CHECK(c.file == std::filesystem::weakly_canonical(dir.path() / "tex" / "wood.png"));
  // Without loading assets a missing file passes (the worker that loads will check) but escaping does not.
  const char* missing = R"({"materials": {"t": {"type": "diffuse", "albedo": {"file": "later.png"}}}})";
  CHECK_NOTHROW(parseIn(missing, dir.path(), /*loadAssets=*/false));
  CHECK_THROWS_AS(parseIn(missing, dir.path(), /*loadAssets=*/true), SceneError);
  CHECK_THROWS_AS(parseIn(R"({"materials": {"t": {"type": "diffuse", "albedo": {"file": "../x.png"}}}})", dir.path(), false),
                  SceneError);
}

TEST_CASE("mesh normals and uvs are carried, degenerate triangles are kept", "[scene]") {
  const SceneDesc d = parseIn(R"({"materials": {"w": {"type": "diffuse"}}, "shapes": [
    {"type": "mesh", "material": "w", "positions": [0,0,0, 1,0,0, 0,1,0, 2,0,0],
     "normals": [0,0,2, 0,0,1, 0,0,1, 0,0,1], "uvs": [0,0, 1,0, 0,1, 1,1], "indices": [0,1,2, 0,0,1, 0,1,3]}]})",
                               {});
  const auto& m = d.shapes.at(0).mesh;
  CHECK(m.triangleCount() == 3);  // (0,0,1) and the collinear (0,1,3) are the tracer's to count and skip
  REQUIRE(m.normals.size() == 4);
  CHECK(m.normals[0] == Vec3(0, 0, 1));  // renormalized
  REQUIRE(m.uvs.size() == 4);
  CHECK(m.uvs[3] == Vec2(1, 1));
}

// Issue 5 / docs/scene-format.md: what the renderer can keep finite is accepted. A zero radius is a point
// (skipped and counted in degenerate_primitives at build), a zero-length normal names no direction (its
// triangles shade with the geometric normal); both used to be 422. Negative radii stay errors.
TEST_CASE("zero radius spheres and zero-length normals are valid input", "[scene]") {
  const SceneDesc d = parseIn(R"({"materials": {"w": {"type": "diffuse"}}, "shapes": [
    {"type": "sphere", "material": "w", "center": [0,0,0], "radius": 0},
    {"type": "sphere", "material": "w", "center": [1,0,0], "radius": -0.0},
    {"type": "sphere", "material": "w", "center": [0,1,0], "radius": 0, "transform": [{"scale": [2,2,2]}, {"translate": [1,0,0]}]},
    {"type": "mesh", "material": "w", "positions": [0,0,0, 1,0,0, 0,1,0], "indices": [0,1,2],
     "normals": [0,0,2, 0,0,0, 0,0,1]},
    {"type": "mesh", "material": "w", "positions": [0,0,0, 1,0,0, 0,1,0], "indices": [0,1,2],
     "normals": [0,0,0, 0,0,1, 0,0,0], "transform": [{"scale": [1,4,1]}, {"rotate": {"axis": [1,0,0], "degrees": 30}}]}]})",
                              {});
  REQUIRE(d.shapes.size() == 5);
  CHECK(d.shapes[0].radius == 0.f);
  CHECK(d.shapes[1].radius == 0.f);
  CHECK(d.shapes[2].radius == 0.f);
  CHECK(d.shapes[2].center == Vec3(1, 2, 0));
  const auto& n = d.shapes[3].mesh.normals;
  CHECK(n[0] == Vec3(0, 0, 1));  // renormalized
  CHECK(n[1] == Vec3(0.f));      // kept zero, not 0/0
  const auto& t = d.shapes[4].mesh.normals;
  CHECK(t[0] == Vec3(0.f));  // zero through the inverse transpose too
  CHECK(t[2] == Vec3(0.f));
  CHECK(glm::length(t[1]) == Approx(1.f));
}

TEST_CASE("1e400 is reported at its own pointer even inside arrays", "[scene]") {
  try {
    (void)parseIn(R"({"materials": {"w": {"type": "diffuse"}}, "shapes": [{"type": "sphere", "material": "w", "center": [0,0,0], "radius": 1},
      {"type": "mesh", "material": "w", "positions": [0,0,0, [1], 1e400], "indices": [0,1,2]}]})",
                  {});
    FAIL("no error");
  } catch (const SceneError& e) {
    CHECK(e.pointer() == "/shapes/1/positions/4");
    CHECK(e.kind() == SceneError::Kind::Invalid);
  }
}

TEST_CASE("curve shapes become tube meshes", "[scene]") {
  const SceneDesc d = parseIn(R"({"materials": {"w": {"type": "diffuse"}}, "shapes": [
    {"type": "curve", "control_points": [0,0,0, 1,1,0, 2,0,0], "width": 0.1, "segments": 10, "material": "w",
     "transform": [{"translate": [0, 0, 5]}]}]})",
                               {});
  REQUIRE(d.shapes.size() == 1);
  const auto& m = d.shapes[0].mesh;
  CHECK(d.shapes[0].type == ShapeType::Mesh);
  CHECK(m.triangleCount() > 0);
  for (const auto& p : m.positions) {
    CHECK(p.z == Approx(5.f).margin(0.11f));  // tube of width 0.1 around the plane z = 5
    CHECK(p.x > -0.2f);
    CHECK(p.x < 2.2f);
  }
}

TEST_CASE("subdivide and simplify run in object space and count triangles", "[scene]") {
  // An octahedron: closed, 8 triangles.
  const std::string octa = R"("positions": [1,0,0, -1,0,0, 0,1,0, 0,-1,0, 0,0,1, 0,0,-1],
     "indices": [0,2,4, 2,1,4, 1,3,4, 3,0,4, 2,0,5, 1,2,5, 3,1,5, 0,3,5])";
  const SceneDesc d = parseIn(R"({"materials": {"w": {"type": "diffuse"}}, "shapes": [
    {"type": "mesh", "material": "w", )" + octa + R"(, "subdivide": 2, "transform": [{"scale": [2,2,2]}]}]})",
                               {});
  CHECK(d.triangleCount() == 8 * 16);
  for (const auto& p : d.shapes[0].mesh.positions) CHECK(glm::length(p) <= 2.0f + 1e-4f);  // Loop shrinks toward the hull
  ParseLimits lim;
  lim.max_triangles = 100;
  try {
    (void)parseIn(R"({"materials": {"w": {"type": "diffuse"}}, "shapes": [{"type": "mesh", "material": "w", )" + octa +
                      R"(, "subdivide": 2}]})",
                  {}, true, lim);
    FAIL("no error");
  } catch (const SceneError& e) {
    CHECK(e.pointer() == "/shapes/0/subdivide");
    CHECK(e.kind() == SceneError::Kind::TooLarge);
  }
}
