// OBJ/MTL as exporters write it, rendered: Windows path separators in texture names, texture options.
#include <catch2/catch.hpp>

#include <fstream>
#include <set>
#include <tuple>
#include <unistd.h>

#include "ImportTestUtil.h"
#include "renderer/core/Error.h"
#include "renderer/geometry/MeshImport.h"

using namespace lucent;
namespace fs = std::filesystem;

namespace {

struct TempDir {
  fs::path path;
  TempDir() {
    path = fs::temp_directory_path() / ("lucent_obj_render_" + std::to_string(::getpid()) + "_" +
                                        std::to_string(reinterpret_cast<std::uintptr_t>(this)));
    fs::create_directories(path / "maps");
  }
  ~TempDir() {
    std::error_code ec;
    fs::remove_all(path, ec);
  }
};

void writeSolidPng(const fs::path& file, Color c) {
  Image img = Image::make(4, 4);
  for (int y = 0; y < 4; ++y)
    for (int x = 0; x < 4; ++x) img.set(x, y, c);
  writeImageAtomic(file, img, ImageFormat::Png);
}

// A unit quad in the z = 0 plane facing +z with uvs, two materials: one per texture statement form.
void writeObj(const fs::path& dir, const std::string& mapA, const std::string& mapB) {
  std::ofstream(dir / "spider.obj") << "mtllib spider.mtl\n"
                                       "v -1 -1 0\nv 0 -1 0\nv 0 1 0\nv -1 1 0\nv 1 -1 0\nv 1 1 0\n"
                                       "vt 0 0\nvt 1 0\nvt 1 1\nvt 0 1\n"
                                       "usemtl left\nf 1/1 2/2 3/3 4/4\n"
                                       "usemtl right\nf 2/1 5/2 6/3 3/4\n";
  std::ofstream(dir / "spider.mtl") << "newmtl left\nKd 1 1 1\n" << mapA << "\n"
                                    << "newmtl right\nKd 1 1 1\n" << mapB << "\n";
}

std::string scene() {
  return R"({"film": {"width": 32, "height": 16},
    "camera": {"type": "orthographic", "position": [0, 0, 5], "look_at": [0, 0, 0], "height": 2},
    "render": {"mode": "path", "spp": 16, "max_depth": 1, "seed": 1, "light_sampling": "bsdf"},
    "materials": {"grey": {"type": "diffuse", "albedo": [0.5, 0.5, 0.5]}},
    "shapes": [{"type": "obj", "file": "spider.obj", "material": "grey"}],
    "lights": [{"type": "environment", "radiance": [1, 1, 1]}]})";
}

// scene() in `mode`, lit by the sun from +x at 45 degrees over the quads (facing +z) instead of the
// environment, with MIS: a quad's radiance is Kd E cos / pi of its shading normal's angle to the sun.
std::string sunScene(const std::string& mode) {
  std::string doc = scene();
  auto swap = [&](const std::string& from, const std::string& to) { doc.replace(doc.find(from), from.size(), to); };
  swap(R"("mode": "path")", "\"mode\": \"" + mode + "\"");
  swap(R"({"type": "environment", "radiance": [1, 1, 1]})",
       R"({"type": "directional", "direction": [-1, 0, -1], "irradiance": [1, 1, 1]})");
  swap(R"("light_sampling": "bsdf")", R"("light_sampling": "mis")");
  return doc;
}

// Renders the OBJ in `dir` under sunScene in path, Whitted and raster mode. The left quad's mapped
// normal points at the sun (n . l = 1), the right one keeps its normal (n . l = cos 45): with Kd 1 the
// right quad is E cos 45 / pi and left / right is sqrt 2 (Lambert), within `ratioEps`.
void checkLeftQuadFacesSun(const std::filesystem::path& dir, const std::string& name, double ratioEps) {
  for (const char* mode : {"path", "whitted", "raster"}) {
    INFO(mode);
    const test::Rendered r = test::renderDoc(sunScene(mode), dir, name + "_" + mode);
    const float left = r.at(12, 8).x, right = r.at(20, 8).x;
    CHECK(right == Approx(1.f / kPi * 0.70710678f).epsilon(0.01));  // Kd 1: E cos 45 / pi
    CHECK(left / right == Approx(1.41421356f).epsilon(ratioEps));
  }
}

}  // namespace

TEST_CASE("obj: backslash texture paths and map_Kd options, as Windows exporters write them", "[obj]") {
  TempDir dir;
  const Color a(0.8f, 0.2f, 0.1f), b(0.1f, 0.3f, 0.9f);
  writeSolidPng(dir.path / "SpiderTex.png", a);
  writeSolidPng(dir.path / "maps" / "Legs.png", b);
  writeObj(dir.path, "map_Kd .\\SpiderTex.png", "map_Kd -s 2 2 1 -o 0.5 0 0 maps\\Legs.png");
  const ImportedScene s = importObj(dir.path / "spider.obj");
  REQUIRE(s.materials.size() == 2);
  CHECK(s.materials[0].base_color_texture.image.file == (dir.path / "SpiderTex.png").lexically_normal());
  CHECK(s.materials[1].base_color_texture.image.file == (dir.path / "maps" / "Legs.png").lexically_normal());

  // Lit by a white environment, a Lambertian quad shows its albedo: the textures' colours (8-bit sRGB).
  const test::Rendered r = test::renderDoc(scene(), dir.path, "obj_backslash");
  for (int k = 0; k < 3; ++k) {
    CHECK(r.at(12, 8)[k] == Approx(a[k]).margin(0.02));  // x = -0.5: the left quad
    CHECK(r.at(20, 8)[k] == Approx(b[k]).margin(0.02));  // x = 0.5: the right quad
  }
}

TEST_CASE("obj: a missing texture is an error at the file pointer naming the path tried", "[obj]") {
  TempDir dir;
  writeSolidPng(dir.path / "SpiderTex.png", Color(0.5f));
  writeObj(dir.path, "map_Kd .\\SpiderTex.png", "map_Kd maps\\Missing.png");
  ParseOptions opt;
  opt.base_dir = dir.path;
  try {
    parseScene(scene(), opt);
    FAIL("no error");
  } catch (const SceneError& e) {
    CHECK(e.pointer() == "/shapes/0/file");
    CHECK_THAT(e.what(), Catch::Contains("maps/Missing.png") && Catch::Contains("not found"));
  }
}

TEST_CASE("obj: MTL illum mirror and glass, Pr/Pm, and every ignored statement warned about", "[obj]") {
  TempDir dir;
  writeSolidPng(dir.path / "SpiderTex.png", Color(0.5f));
  std::ofstream(dir.path / "spider.obj") << "mtllib spider.mtl\nv -1 -1 0\nv 1 -1 0\nv 1 1 0\n"
                                            "usemtl chrome\nf 1 2 3\nusemtl glass\nf 1 2 3\nusemtl pbr\nf 1 2 3\n"
                                            "usemtl plain\nf 1 2 3\n";
  std::ofstream(dir.path / "spider.mtl") << "newmtl chrome\nKd 0.1 0.1 0.1\nKs 0.9 0.8 0.7\nillum 3\n"
                                            "newmtl glass\nKd 1 1 1\nNi 1.33\nillum 7\nd 1\n"
                                            "newmtl pbr\nKd 0.6 0.5 0.4\nPr 0.3\nPm 1\n"
                                            "newmtl plain\nKa 0.2 0.2 0.2\nKd 0.5 0.5 0.5\nmap_Bump -bm 2 .\\SpiderTex.png\n"
                                            "d 0.5\nfrobnicate 3\n";
  std::ofstream(dir.path / "s.json")
      << R"({"materials": {"grey": {"type": "diffuse"}}, "shapes": [{"type": "obj", "file": "spider.obj", "material": "grey"}]})";
  const SceneDesc d = loadSceneFile(dir.path / "s.json");
  auto mat = [&](const std::string& name) -> const MaterialDesc& {
    for (const MaterialDesc& m : d.materials)
      if (m.name == "/shapes/0/" + name) return m;
    FAIL("no material " << name);
    return d.materials[0];
  };
  CHECK(mat("chrome").type == MaterialType::Mirror);
  CHECK(mat("chrome").albedo.value == Color(0.9f, 0.8f, 0.7f));
  CHECK(mat("glass").type == MaterialType::Dielectric);
  CHECK(mat("glass").ior == Approx(1.33f));
  CHECK(mat("pbr").type == MaterialType::Microfacet);
  CHECK(mat("pbr").roughness == Approx(0.3f));
  CHECK(mat("pbr").metallic == Approx(1.f));
  CHECK(mat("plain").type == MaterialType::Diffuse);
  // map_Bump is a normal map with -bm as its scale; d < 1 without map_d a uniform transparency.
  CHECK(mat("plain").normal_map.isTexture());
  CHECK(mat("plain").normal_map.data);
  CHECK(mat("plain").normal_scale == 2.f);
  CHECK(mat("plain").alpha_mode == AlphaMode::Blend);
  CHECK(mat("plain").alpha.value.x == 0.5f);
  CHECK(mat("glass").alpha_mode == AlphaMode::Opaque);
  // Ka and the unknown statement are said, at the shape's file pointer; what is read is not.
  std::string all;
  for (const SceneWarning& w : d.warnings) {
    CHECK(w.pointer == "/shapes/0/file");
    all += w.message + "\n";
  }
  INFO(all);
  CHECK_THAT(all, Catch::Contains("material 'plain': 'Ka' ignored"));
  CHECK_THAT(all, Catch::Contains("material 'plain': 'frobnicate' ignored"));
  CHECK(all.find("'map_Bump'") == std::string::npos);
  CHECK(all.find("'d'") == std::string::npos);
}

TEST_CASE("obj: map_d cuts out, map_Ke emits per texel, map_Ks is read (path, Whitted, raster)", "[obj][alpha]") {
  TempDir dir;
  // map_d: a grey image (no alpha channel: its value is the coverage), white on the left half of the
  // texture, black on the right. map_Ke: red, times Ke 2. map_Ks: black (a Phong material with ks 0).
  Image cut = Image::make(4, 4);
  for (int y = 0; y < 4; ++y)
    for (int x = 0; x < 4; ++x) cut.set(x, y, Color(x < 2 ? 1.f : 0.f));
  writeImageAtomic(dir.path / "cut.png", cut, ImageFormat::Png);
  writeSolidPng(dir.path / "glow.png", Color(1.f, 0.f, 0.f));
  writeSolidPng(dir.path / "spec.png", Color(0.f));
  writeObj(dir.path, "map_d cut.png\nKd 0.2 0.2 0.2\nNs 10\nmap_Ks spec.png", "Kd 0 0 0\nKe 2 2 2\nmap_Ke glow.png");
  ParseOptions opt;
  opt.base_dir = dir.path;
  const SceneDesc d = parseScene(scene(), opt);
  std::string all;
  for (const SceneWarning& w : d.warnings) all += w.message + "\n";
  INFO(all);
  CHECK(d.warnings.empty());
  for (const MaterialDesc& m : d.materials) {
    if (m.name == "/shapes/0/left") {
      CHECK(m.type == MaterialType::Phong);
      CHECK(m.ks_texture.isTexture());
      CHECK(m.alpha_mode == AlphaMode::Mask);
      CHECK(m.alpha.channels == ImageChannels::AlphaOrGrey);
    }
    if (m.name == "/shapes/0/right") CHECK(m.emission_texture.isTexture());
  }
  // Film columns: x = -2 + (c + 0.5) / 8. The left quad spans x in [-1, 0] (u = 0..1): kept for
  // x < -0.5 (column 9), cut out beyond (column 14: the environment behind, radiance 1). The right
  // quad (column 20) emits 2 x red.
  for (const char* mode : {"path", "whitted", "raster"}) {
    INFO(mode);
    std::string doc = scene();
    doc.replace(doc.find("\"mode\": \"path\""), 14, std::string("\"mode\": \"") + mode + "\"");
    const test::Rendered r = test::renderDoc(doc, dir.path, std::string("obj_cutout_") + mode);
    for (int k = 0; k < 3; ++k) {
      CHECK(r.at(9, 8)[k] == Approx(0.2f).margin(0.02));
      CHECK(r.at(14, 8)[k] == Approx(1.f).margin(0.01));
    }
    CHECK(r.at(20, 8).x == Approx(2.f).margin(0.02));
    CHECK(r.at(20, 8).y == Approx(0.f).margin(0.01));
  }
}

TEST_CASE("obj: map_Bump with an RGB image is a tangent-space normal map, a constant grey one (a flat height map) leaves the normal", "[obj][normalmap]") {
  TempDir dir;
  // Texel (0.854, 0.5, 0.854) tilts the normal 45 degrees towards +u (= +x on these quads), stored raw:
  // PNG files are sRGB-encoded by writeImageAtomic, normal maps are read as data (not decoded), so the
  // value given is the one that encodes to the wanted code.
  const float t = 0.5f + 0.5f * 0.70710678f;
  writeSolidPng(dir.path / "normal.png", Color(srgbToLinear(t), srgbToLinear(0.5f), srgbToLinear(t)));
  writeSolidPng(dir.path / "height.png", Color(0.3f));
  writeObj(dir.path, "map_Bump -bm 1 normal.png", "bump height.png");
  checkLeftQuadFacesSun(dir.path, "obj_normal", 0.01);
}

TEST_CASE("obj: a grey map_Bump is a height map, turned into the normal map of its bumps (path, Whitted, raster)", "[obj][normalmap][bump]") {
  TempDir dir;
  // Height falling by 0.05 per texel towards +u (= +x) over a 16-texel ramp: slope 0.05 per texel, times
  // -bm 20 = 1, a normal tilted 45 degrees towards +x (heights are data: stored so that they encode to
  // those codes, as for the normal map above). Only the ramp's interior is looked at (the image repeats,
  // so its first and last columns slope the other way).
  Image ramp = Image::make(16, 4);
  for (int y = 0; y < 4; ++y)
    for (int x = 0; x < 16; ++x) ramp.set(x, y, Color(srgbToLinear(0.8f - 0.05f * float(x))));
  writeImageAtomic(dir.path / "height.png", ramp, ImageFormat::Png);
  writeObj(dir.path, "map_Bump -bm 20 height.png", "");
  // Without the height map read as bumps the ratio would be 1.
  checkLeftQuadFacesSun(dir.path, "obj_bump", 0.02);
}

TEST_CASE("obj: the spider of assimp-testmodels (Debian), its MTL naming textures with Windows backslashes, renders its textures", "[obj][debian]") {
  // The file of issue 14's report: spider.mtl names every texture `.\wal67ar_small.jpg` and so on (a
  // Windows exporter's separators). In raster mode under a white environment alone, a pixel is
  // kd x L_env exactly (the rasterizer's ambient term is unoccluded), so the image shows the albedo: the
  // JPEG textures' detail (hundreds of distinct colours), not the five constant Kd of its materials.
  const fs::path dir = "/usr/share/assimp/models/OBJ";
  if (!fs::exists(dir / "spider.obj")) {
    WARN("assimp-testmodels is not installed (deploy/deps.sh installs it for the full suite): skipped");
    return;
  }
  const std::string doc = R"({"film": {"width": 64, "height": 64},
    "camera": {"type": "orthographic", "position": [-17, 200, 0], "look_at": [-17, 0, 0], "up": [0, 0, -1], "height": 200},
    "render": {"mode": "raster", "spp": 1},
    "materials": {"grey": {"type": "diffuse", "albedo": [0.5, 0.5, 0.5]}},
    "shapes": [{"type": "obj", "file": "spider.obj", "material": "grey"}],
    "lights": [{"type": "environment", "radiance": [1, 1, 1]}]})";
  ParseOptions opt;
  opt.base_dir = dir;
  const SceneDesc d = parseScene(doc, opt);
  int textured = 0;
  for (const MaterialDesc& m : d.materials) textured += m.albedo.isTexture() ? 1 : 0;
  CHECK(textured >= 4);
  const test::Rendered r = test::renderDoc(doc, dir, "spider");
  std::set<std::tuple<int, int, int>> colours;
  int covered = 0;
  for (int y = 0; y < 64; ++y)
    for (int x = 0; x < 64; ++x) {
      const Color c = r.at(x, y);
      REQUIRE(isFinite(c));
      if (c == Color(1.f)) continue;  // the environment behind
      ++covered;
      CHECK(maxComponent(c) <= 1.f);  // an albedo, under L_env = 1
      colours.insert({int(c.x * 255.f), int(c.y * 255.f), int(c.z * 255.f)});
    }
  INFO(covered << " covered pixels, " << colours.size() << " distinct colours");
  CHECK(covered > 300);
  CHECK(colours.size() > 100);
}
