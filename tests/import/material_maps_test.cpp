// Normal maps, cut-outs (alpha MASK / BLEND), emissive textures and vertex colours: Blender-exported
// files (tests/data/blender/make_blender_gltf.py) and scenes built here, rendered in path, Whitted and
// raster; what the image shows at known pixels against the analytic answer.
#include <catch2/catch.hpp>

#include <cmath>

#include "ImportTestUtil.h"
#include "renderer/shading/Bsdf.h"
#include "renderer/shading/Materials.h"
#include "renderer/shading/NormalMap.h"

using namespace lucent;

namespace {

const auto kBlender = test::dataDir() / "blender";
constexpr float kS = 0.70710678f;  // cos 45 degrees

const char* modeName(RenderMode m) { return m == RenderMode::Path ? "path" : m == RenderMode::Whitted ? "whitted" : "raster"; }

struct Out {
  Image image;
  Counters counters;
  Plan plan;
};

Out renderDesc(SceneDesc s) {
  auto scene = std::make_shared<const SceneDesc>(std::move(s));
  RenderSession session(scene);
  StopToken stop;
  const RenderReport rep = render(session, {}, stop);
  return {session.film().resolve(), rep.counters, rep.plan};
}

// The square [-h, h]^2 of the plane y, facing +y, uv (0, 0) at (-h, -h) (the image's top-left seen from
// above with up = -z), as Blender's plane exports.
TriangleMesh quad(float y, float h) {
  TriangleMesh m;
  m.positions = {{-h, y, -h}, {h, y, -h}, {h, y, h}, {-h, y, h}};
  m.normals.assign(4, Vec3(0, 1, 0));
  m.uvs = {{0, 0}, {1, 0}, {1, 1}, {0, 1}};
  m.indices = {0, 2, 1, 0, 3, 2};
  return m;
}

// Seen from above (orthographic, height 2, up = -z), lit by a directional light straight down.
SceneDesc topDown(RenderMode mode, int size) {
  SceneDesc s;
  s.film = {size, size};
  s.camera.type = CameraType::Orthographic;
  s.camera.position = Vec3(0, 5, 0);
  s.camera.look_at = Vec3(0.f);
  s.camera.up = Vec3(0, 0, -1);
  s.camera.height = 2.f;
  s.render.mode = mode;
  s.render.spp = 4;
  s.render.max_depth = 1;
  s.render.seed = 1;
  LightDesc sun;
  sun.type = LightType::Directional;
  sun.direction = Vec3(0, -1, 0);
  sun.irradiance = Color(1.f);
  s.lights.push_back(sun);
  return s;
}

void addShape(SceneDesc& s, TriangleMesh mesh, MaterialDesc m) {
  s.materials.push_back(std::move(m));
  ShapeDesc shape;
  shape.mesh = std::move(mesh);
  shape.material = int(s.materials.size()) - 1;
  shape.pointer = "/shapes/" + std::to_string(s.shapes.size());
  s.shapes.push_back(std::move(shape));
}

MaterialDesc diffuse(Color albedo) {
  MaterialDesc m;
  m.type = MaterialType::Diffuse;
  m.albedo.value = albedo;
  return m;
}

// A checker normal map: cells with texel a (u, v both < 0.5 and both >= 0.5) and b.
ColorDesc checkerNormals(Color a, Color b) {
  ColorDesc c;
  c.kind = ColorDesc::Kind::Checker;
  c.checker_scale = 2.f;
  c.checker_a = a;
  c.checker_b = b;
  c.filter = TextureFilter::Nearest;
  c.data = true;
  return c;
}

const RenderMode kModes[] = {RenderMode::Path, RenderMode::Whitted, RenderMode::Raster};

std::string litQuad(const std::string& file, const std::string& mode, const std::string& direction, int spp = 4) {
  return R"({"film": {"width": 32, "height": 32},
    "camera": {"type": "orthographic", "position": [0, 5, 0], "look_at": [0, 0, 0], "up": [0, 0, -1], "height": 2},
    "render": {"mode": ")" + mode + R"(", "spp": )" + std::to_string(spp) + R"(, "max_depth": 1, "seed": 3},
    "shapes": [{"type": "gltf", "file": ")" + file + R"("}],
    "lights": [{"type": "directional", "direction": )" + direction + R"(, "irradiance": [1, 1, 1]}]})";
}

}  // namespace

TEST_CASE("normal map: hemisphere and zero-vector guards (no black pixel, no NaN) in every mode", "[normalmap]") {
  // Cell a decodes to the zero vector (normalizing it is NaN); cell b to (1, 0, -0.4): below the surface,
  // so n . l < 0 for the sun overhead (raster would shade it black, only the ambient term left).
  const Color zero(0.5f), below(1.f, 0.5f, 0.3f);
  for (RenderMode mode : kModes) {
    INFO(modeName(mode));
    SceneDesc s = topDown(mode, 16);
    MaterialDesc m = diffuse(Color(0.8f));
    m.normal_map = checkerNormals(zero, below);
    addShape(s, quad(0.f, 1.f), m);
    const Out o = renderDesc(s);
    CHECK(o.counters[Counters::nan_samples] == 0);
    float lo = kInfinity;
    for (int y = 0; y < 16; ++y)
      for (int x = 0; x < 16; ++x) {
        const Color c = o.image.at(x, y);
        REQUIRE(isFinite(c));
        lo = std::min({lo, c.x, c.y, c.z});
      }
    CHECK(lo > 0.f);
    // The zero-vector cell keeps the interpolated normal: Lambert, 0.8 / pi under irradiance 1.
    CHECK(o.image.at(4, 4).x == Approx(0.8f / kPi).epsilon(1e-3));
    // The bent normal sits just above the surface (cos >= kMinNormalMapCos, but not above 0.05 here).
    const float b = o.image.at(12, 4).x;
    CHECK(b >= 0.8f / kPi * kMinNormalMapCos * 0.99f);
    CHECK(b < 0.8f / kPi * 0.05f);
  }
}

TEST_CASE("normal map: degenerate uvs give no tangent, so the interpolated normal is kept", "[normalmap]") {
  for (RenderMode mode : kModes) {
    INFO(modeName(mode));
    SceneDesc s = topDown(mode, 8);
    MaterialDesc m = diffuse(Color(0.8f));
    m.normal_map = checkerNormals(Color(0.5f, 0.5f, 1.f), Color(1.f, 0.5f, 0.5f));  // b: 90 degrees over
    TriangleMesh q = quad(0.f, 1.f);
    q.uvs.assign(4, Vec2(0.75f, 0.25f));  // every vertex in cell b: a tangent would be 0/0
    addShape(s, q, m);
    const Out o = renderDesc(s);
    CHECK(o.counters[Counters::nan_samples] == 0);
    for (int y = 0; y < 8; ++y)
      for (int x = 0; x < 8; ++x) CHECK(o.image.at(x, y).x == Approx(0.8f / kPi).epsilon(1e-3));
  }
  CHECK(triangleTangent(Vec3(0.f), Vec3(1, 0, 0), Vec3(0, 0, 1), Vec2(0.5f), Vec2(0.5f), Vec2(0.5f), Vec3(0, 1, 0)) == Vec4(0.f));
  CHECK(triangleTangent(Vec3(0.f), Vec3(1, 0, 0), Vec3(0, 0, 1), Vec2(0.f), Vec2(1, 1), Vec2(2, 2), Vec3(0, 1, 0)) == Vec4(0.f));
}

TEST_CASE("normal map: Blender's normalTexture, with TANGENT and without, against the analytic n . l", "[normalmap][blender]") {
  // The sun comes from +x, 45 degrees up: wi = (1, 1, 0) / sqrt 2. The left half's normal is tilted 45
  // degrees towards +u = +x, i.e. straight at the sun (n . l = 1); the right half is flat (n . l = cos 45).
  // Path: L = f(wo, wi) n.l with the glTF BRDF, and by reciprocity f is the same pair of angles on both
  // halves, so the halves differ by exactly 1 / cos 45. A tilt the wrong way (-x) would give n . l = 0.
  const Bsdf white = Bsdf::microfacet(Color(1.f), 1.f, 0.f);
  const float f = white.eval(Vec3(0, 0, 1), Vec3(kS, 0, kS)).x;
  for (const char* file : {"normal_map_quad.glb", "normal_map_quad_notangents.glb"}) {
    for (const char* mode : {"path", "whitted", "raster"}) {
      INFO(file << " " << mode);
      const test::Rendered r = test::renderDoc(litQuad(file, mode, "[-1, -1, 0]"), kBlender, std::string("normal_") + mode);
      const float tilted = r.at(8, 16).x, flat = r.at(24, 16).x;
      CHECK(tilted / flat == Approx(1.f / kS).epsilon(0.01));
      if (std::string(mode) == "path") {
        CHECK(tilted == Approx(f).epsilon(0.01));
        CHECK(flat == Approx(f * kS).epsilon(0.01));
      }
    }
  }
}

namespace {

// Blender's cut-out quad (right half alpha 0) lifted to y = 1 over a grey ground; the sun travels
// (1, -1, 0) / sqrt 2, so a point (x, 1, z) of the quad shadows (x + 1, 0, z). Film columns: world
// x = 0.5 + (column + 0.5 - 80) / 32.
std::string cutoutScene(const std::string& mode, bool withQuad = true) {
  return R"({"film": {"width": 160, "height": 64},
    "camera": {"type": "orthographic", "position": [0.5, 5, 0], "look_at": [0.5, 0, 0], "up": [0, 0, -1], "height": 2},
    "render": {"mode": ")" + mode + R"(", "spp": 4, "max_depth": 1, "seed": 3},
    "materials": {"ground": {"type": "diffuse", "albedo": [0.5, 0.5, 0.5]}},
    "shapes": [)" + (withQuad ? std::string(R"({"type": "gltf", "file": "alpha_mask_quad.glb", "transform": [{"translate": [0, 1, 0]}]},)") : "") +
         R"({"type": "mesh", "positions": [-4, 0, -4, 4, 0, -4, 4, 0, 4, -4, 0, 4], "indices": [0, 2, 1, 0, 3, 2], "material": "ground"}],
    "lights": [{"type": "directional", "direction": [1, -1, 0], "irradiance": [1, 1, 1]}]})";
}

}  // namespace

TEST_CASE("alpha MASK: Blender's cut-out shows what is behind, and its shadow has the hole too", "[alpha][blender]") {
  const float lit = 0.5f / kPi * kS;  // the ground in the sun: albedo / pi * E cos 45
  for (const char* mode : {"path", "whitted", "raster", "raster msaa 4"}) {
    INFO(mode);
    const bool msaa = std::string(mode) == "raster msaa 4";
    std::string doc = cutoutScene(msaa ? "raster" : mode);
    if (msaa) doc.replace(doc.find("\"spp\": 4"), 8, "\"spp\": 4, \"msaa\": 4");
    ParseOptions opt;
    opt.base_dir = kBlender;
    const SceneDesc d = parseScene(doc, opt);
    const Plan p = plan(d, d.render);
    CHECK(p.has(Effect::AlphaTest));
    const test::Rendered r = test::renderDoc(doc, kBlender, std::string("cutout_") + (msaa ? "msaa" : mode));
    const Color quadOpaque = r.at(48, 32), hole = r.at(80, 32), holeShadow = r.at(112, 32), ground = r.at(144, 32),
                groundLeft = r.at(16, 32);
    INFO("opaque " << quadOpaque.x << " hole " << hole.x << " shadow-hole " << holeShadow.x << " ground " << ground.x);
    CHECK(ground.x == Approx(lit).epsilon(0.01));
    CHECK(groundLeft.x == Approx(lit).epsilon(0.01));
    CHECK(quadOpaque.x > 3.f * quadOpaque.y);  // the red quad where alpha is 1
    // Through the hole: the ground, in the shadow of the quad's opaque half (black: no other light).
    CHECK(hole.x < 0.01f * lit);
    // Where the hole's shadow would fall: lit, the light passed through the hole.
    CHECK(holeShadow.x == Approx(lit).epsilon(0.02));
    CHECK(holeShadow.y == Approx(lit).epsilon(0.02));
  }
}

TEST_CASE("alpha: opaque scenes plan no alpha test", "[alpha][plan]") {
  ParseOptions opt;
  opt.base_dir = kBlender;
  const SceneDesc d = parseScene(cutoutScene("path", false), opt);
  const Plan p = plan(d, d.render);
  CHECK_FALSE(p.has(Effect::AlphaTest));
  bool said = false;
  for (const Plan::Skip& s : p.skipped) said |= s.effect == Effect::AlphaTest && !s.reason.empty();
  CHECK(said);
}

TEST_CASE("alpha BLEND: stochastic transparency converges to the blend (path, Whitted, raster)", "[alpha]") {
  // A red quad of alpha 0.25 at y = 1 over a grey ground, the sun overhead. A camera ray sees the quad
  // with probability 0.25, else the ground, which the shadow ray reaches with probability 0.75:
  // R = 0.25 / pi + 0.75 * 0.75 * 0.5 / pi, G = 0.75 * 0.75 * 0.5 / pi.
  const double g = 0.75 * 0.75 * 0.5 / kPi, r = 0.25 / kPi + g;
  for (RenderMode mode : {RenderMode::Path, RenderMode::Whitted, RenderMode::Raster}) {
    INFO(modeName(mode));
    SceneDesc s = topDown(mode, 16);
    s.render.spp = 64;
    MaterialDesc glassy = diffuse(Color(1.f, 0.f, 0.f));
    glassy.alpha_mode = AlphaMode::Blend;
    glassy.alpha.value = Color(0.25f);
    addShape(s, quad(1.f, 1.f), glassy);
    addShape(s, quad(0.f, 4.f), diffuse(Color(0.5f)));
    const Out o = renderDesc(s);
    CHECK(o.plan.has(Effect::AlphaTest));
    double sr = 0, sg = 0;
    for (int y = 0; y < 16; ++y)
      for (int x = 0; x < 16; ++x) sr += o.image.at(x, y).x, sg += o.image.at(x, y).y;
    sr /= 256, sg /= 256;
    CHECK(sr == Approx(r).epsilon(0.05));
    CHECK(sg == Approx(g).epsilon(0.08));
  }
}

TEST_CASE("emissive texture: Blender's emissiveTexture x strength 2 is the radiance seen", "[emission][blender]") {
  for (const char* mode : {"path", "whitted", "raster"}) {
    INFO(mode);
    std::string doc = litQuad("emissive_texture_quad.glb", mode, "[0, -1, 0]");
    doc.replace(doc.find("\"irradiance\": [1, 1, 1]"), 23, "\"irradiance\": [0, 0, 0]");
    const test::Rendered r = test::renderDoc(doc, kBlender, std::string("emissive_texture_") + mode);
    const Color want[4] = {{2, 0, 0}, {0, 2, 0}, {0, 0, 2}, {2, 2, 2}};
    const Color got[4] = {r.at(8, 8), r.at(24, 8), r.at(8, 24), r.at(24, 24)};
    for (int q = 0; q < 4; ++q)
      for (int k = 0; k < 3; ++k) CHECK(got[q][k] == Approx(want[q][k]).margin(0.01));
  }
}

TEST_CASE("emissive texture: light sampling sees the texel, not the factor", "[emission]") {
  // A lamp at y = 2 facing down, red where x < 0 and black where x > 0 (a checker of one cell per unit
  // of u, u = 0..2 across it); a white floor at y = 0 seen from a camera plane at y = 1 (below the lamp).
  // Under the black half the floor gets light from the red half only: no green, no blue.
  for (RenderMode mode : {RenderMode::Path, RenderMode::Whitted}) {
    INFO(modeName(mode));
    SceneDesc s = topDown(mode, 8);
    s.camera.position = Vec3(0, 1, 0);
    s.lights.clear();
    s.render.spp = 16;
    MaterialDesc lamp = diffuse(Color(0.f));
    lamp.emission = Color(1.f);
    lamp.emission_texture = checkerNormals(Color(1.f, 0.f, 0.f), Color(0.f));
    lamp.emission_texture.checker_scale = 1.f;
    TriangleMesh l = quad(2.f, 4.f);
    l.indices = {0, 1, 2, 0, 2, 3};  // facing down
    l.uvs = {{0, 0}, {2, 0}, {2, 0}, {0, 0}};
    addShape(s, l, lamp);
    addShape(s, quad(0.f, 1.f), diffuse(Color(0.8f)));
    const Out o = renderDesc(s);
    const Color c = o.image.at(6, 4);  // x = 0.625: under the black half
    CHECK(c.x > 0.01f);
    CHECK(c.y == 0.f);
    CHECK(c.z == 0.f);
  }
}

TEST_CASE("vertex colours: Blender's COLOR_0 multiplies the base colour (spec BRDF at known pixels)", "[color0][blender]") {
  // Red on the x = -1 edge, blue on x = +1: linear in u = (x + 1) / 2 on both triangles, so the pixel
  // centre of column c has (1 - u, 0, u) with u = (c + 0.5) / 32. Sun overhead: L = f(n, n) per channel.
  const float ul = 8.5f / 32.f, ur = 24.5f / 32.f;
  const Color left(1.f - ul, 0.f, ul), right(1.f - ur, 0.f, ur);
  const test::Rendered r = test::renderDoc(litQuad("vertex_color_quad.glb", "path", "[0, -1, 0]"), kBlender, "color0_path");
  const Color fl = Bsdf::microfacet(left, 1.f, 0.f).eval(Vec3(0, 0, 1), Vec3(0, 0, 1));
  const Color fr = Bsdf::microfacet(right, 1.f, 0.f).eval(Vec3(0, 0, 1), Vec3(0, 0, 1));
  for (int k = 0; k < 3; ++k) {
    CHECK(r.at(8, 16)[k] == Approx(fl[k]).epsilon(0.01));
    CHECK(r.at(24, 16)[k] == Approx(fr[k]).epsilon(0.01));
  }
  for (const char* mode : {"whitted", "raster"}) {
    INFO(mode);
    const test::Rendered m = test::renderDoc(litQuad("vertex_color_quad.glb", mode, "[0, -1, 0]"), kBlender);
    CHECK(m.at(8, 16).x > 2.f * m.at(8, 16).z);
    CHECK(m.at(24, 16).z > 2.f * m.at(24, 16).x);
    CHECK(m.at(8, 16).y < 0.2f * m.at(8, 16).x);
  }
}
