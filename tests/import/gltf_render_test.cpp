// glTF files exported by Blender (tests/data/blender/make_blender_gltf.py), rendered: what the image shows.
#include <catch2/catch.hpp>

#include <nlohmann/json.hpp>

#include <fstream>
#include <unistd.h>

#include "ImportTestUtil.h"
#include "renderer/core/Error.h"
#include "renderer/geometry/MeshImport.h"
#include "renderer/shading/Bsdf.h"

using namespace lucent;

namespace {

const auto kBlender = test::dataDir() / "blender";

// The exported plane is glTF's XZ square [-1, 1]^2 facing +y; the image's top edge is at -z. Seen from
// above with an orthographic camera of height 2 (up = -z), the film shows the texture upright.
std::string quadScene(const std::string& file, const std::string& mode) {
  return R"({"film": {"width": 32, "height": 32},
    "camera": {"type": "orthographic", "position": [0, 5, 0], "look_at": [0, 0, 0], "up": [0, 0, -1], "height": 2},
    "render": {"mode": ")" + mode + R"(", "spp": 64, "max_depth": 2, "seed": 3},
    "shapes": [{"type": "gltf", "file": ")" + file + R"("}],
    "lights": [{"type": "environment", "radiance": [1, 1, 1]},
               {"type": "directional", "direction": [0, -1, 0], "irradiance": [1, 1, 1]}]})";
}

// The quadrants' base colours are red (top-left), green (top-right), blue (bottom-left), white
// (bottom-right). Lit uniformly, each pixel is k * base + s per channel (the dielectric specular s
// is colourless), so every channel is either "white level" or "black level": the texture's colours at
// those pixels, not a white material (which the dropped texture used to give).
void checkQuadrants(const test::Rendered& r) {
  const Color red = r.at(8, 8), green = r.at(24, 8), blue = r.at(8, 24), white = r.at(24, 24);
  const float hi = white.x, lo = red.y;
  INFO("red " << red.x << " " << red.y << " " << red.z << "; green " << green.x << " " << green.y << " " << green.z
              << "; blue " << blue.x << " " << blue.y << " " << blue.z << "; white " << white.x);
  CHECK(hi - lo > 0.5f);
  const float tol = 0.05f * hi;
  auto near = [&](float v, float want) { return std::abs(v - want) < tol; };
  CHECK(near(red.x, hi));
  CHECK(near(red.z, lo));
  CHECK(near(green.x, lo));
  CHECK(near(green.y, hi));
  CHECK(near(green.z, lo));
  CHECK(near(blue.x, lo));
  CHECK(near(blue.y, lo));
  CHECK(near(blue.z, hi));
  CHECK(near(white.y, hi));
  CHECK(near(white.z, hi));
}

}  // namespace

TEST_CASE("gltf: Blender .glb with the base colour image in a buffer view", "[gltf][blender]") {
  const ImportedScene s = importGltf(kBlender / "textured_quad.glb");
  REQUIRE(s.materials.size() == 1);
  CHECK(s.materials[0].base_color_texture.image.embedded());
  CHECK(s.materials[0].base_color_texture.image.bytes->substr(1, 3) == "PNG");
  for (const char* mode : {"path", "raster"})
    checkQuadrants(test::renderDoc(quadScene("textured_quad.glb", mode), kBlender, std::string("glb_") + mode));
}

TEST_CASE("gltf: .gltf with the image as a data: URI, and with a data: URI buffer", "[gltf][blender]") {
  const ImportedScene s = importGltf(kBlender / "textured_quad_datauri.gltf");
  REQUIRE(s.materials.size() == 1);
  CHECK(s.materials[0].base_color_texture.image.embedded());
  checkQuadrants(test::renderDoc(quadScene("textured_quad_datauri.gltf", "path"), kBlender, "datauri_path"));
  checkQuadrants(test::renderDoc(quadScene("textured_quad_embedded.gltf", "path"), kBlender, "embedded_path"));
}

namespace {

// Seen straight down with a straight-down directional light of irradiance 1 and nothing else, a pixel
// is f(n, n) exactly (path mode, one bounce): the microfacet BSDF at normal incidence (its formulas, the
// spec's appendix B terms plus the energy terms, are checked in tests/shading/gltf_brdf_test.cpp; here
// what matters is that the file's parameters reach it).
double specAtNormal(double base, double metallic, double roughness) {
  const Vec3 n(0.f, 0.f, 1.f);
  return Bsdf::microfacet(Color(float(base)), float(roughness), float(metallic)).eval(n, n).x;
}

std::string topLit(const std::string& file) {
  return R"({"film": {"width": 32, "height": 32},
    "camera": {"type": "orthographic", "position": [0, 5, 0], "look_at": [0, 0, 0], "up": [0, 0, -1], "height": 2},
    "render": {"mode": "path", "spp": 4, "max_depth": 1, "seed": 3},
    "shapes": [{"type": "gltf", "file": ")" + file + R"("}],
    "lights": [{"type": "directional", "direction": [0, -1, 0], "irradiance": [1, 1, 1]}]})";
}

}  // namespace

TEST_CASE("gltf: Blender metallic-roughness texture (B metal, G rough, linear) gives the spec's radiance", "[gltf][blender]") {
  const ImportedScene s = importGltf(kBlender / "metal_rough_quad.glb");
  REQUIRE(s.materials.size() == 1);
  CHECK(!s.materials[0].metallic_roughness_texture.empty());
  const test::Rendered r = test::renderDoc(topLit("metal_rough_quad.glb"), kBlender, "metal_rough");
  // Left half: metal 1, roughness 0.2 (a highlight of ~25 at the mirror direction); right half: a
  // rough dielectric (0.156). An sRGB-decoded roughness (0.2 -> 0.033) would be 1300 times brighter.
  const double metal = specAtNormal(0.5, 1.0, 0.2), rough = specAtNormal(0.5, 0.0, 1.0);
  for (int k = 0; k < 3; ++k) {
    CHECK(r.at(8, 16)[k] == Approx(metal).epsilon(0.02));
    CHECK(r.at(24, 16)[k] == Approx(rough).epsilon(0.02));
  }
}

TEST_CASE("gltf: KHR_materials_emissive_strength scales the emitted radiance", "[gltf][blender]") {
  // The quad is an area light itself, so next-event estimation picks it or the sun by power: at 4 spp a
  // pixel's specular part carries that selection noise (0.74x-1.48x); at 64 it is within 0.1 %.
  std::string doc = topLit("emissive_quad.glb");
  doc.replace(doc.find("\"spp\": 4"), 8, "\"spp\": 64");
  const test::Rendered r = test::renderDoc(doc, kBlender, "emissive");
  // Black base colour: what is left of the directional light is the dielectric coating's F0 D V at normal
  // incidence (roughness 0.5); the rest is the emission (1, 0.5, 0.25) x 4.
  const double spec = specAtNormal(0.0, 0.0, 0.5);
  CHECK(r.at(16, 16).x == Approx(4.0 + spec).epsilon(0.01));
  CHECK(r.at(16, 16).y == Approx(2.0 + spec).epsilon(0.01));
  CHECK(r.at(16, 16).z == Approx(1.0 + spec).epsilon(0.01));
}

TEST_CASE("gltf: ignored features and extensions are warnings with pointers - unsupported required ones errors",
          "[gltf][warnings]") {
  namespace fs = std::filesystem;
  const fs::path dir = fs::temp_directory_path() / ("lucent_gltf_warn_" + std::to_string(::getpid()));
  fs::create_directories(dir);
  // Blender's quad (image as a data: URI) with an occlusion texture, MASK alpha, an unknown extension and
  // a texture transform of u + 0.5: the film's left half then shows the image's right half.
  nlohmann::json doc;
  std::ifstream(kBlender / "textured_quad_datauri.gltf") >> doc;
  doc["extensionsUsed"] = {"EXT_made_up", "KHR_texture_transform"};
  nlohmann::json& mat = doc["materials"][0];
  mat["occlusionTexture"] = {{"index", 0}};
  mat["alphaMode"] = "MASK";
  doc["cameras"] = {{{"type", "perspective"}, {"perspective", {{"yfov", 0.8}, {"znear", 0.1}}}}};
  mat["pbrMetallicRoughness"]["baseColorTexture"]["extensions"]["KHR_texture_transform"] = {{"offset", {0.5, 0}}};
  std::ofstream(dir / "quad.gltf") << doc.dump();
  const std::string scene = quadScene("quad.gltf", "path");
  ParseOptions opt;
  opt.base_dir = dir;
  const SceneDesc d = parseScene(scene, opt);
  std::string all;
  for (const SceneWarning& w : d.warnings) {
    CHECK(w.pointer == "/shapes/0/file");
    all += w.message + "\n";
  }
  INFO(all);
  CHECK_THAT(all, Catch::Contains("/extensionsUsed: extension EXT_made_up is not supported"));
  CHECK(all.find("extension KHR_texture_transform") == std::string::npos);
  CHECK_THAT(all, Catch::Contains("/materials/0 (\"QuadrantMaterial\")/occlusionTexture: ignored"));
  // MASK is read (the image has no alpha channel: alpha 1 everywhere, nothing cut out).
  CHECK(all.find("alphaMode") == std::string::npos);
  CHECK_THAT(all, Catch::Contains("/cameras: 1 camera(s) ignored"));
  const test::Rendered r = test::renderDoc(scene, dir, "texture_transform");
  const Color leftTop = r.at(8, 8), rightTop = r.at(24, 8);
  CHECK(leftTop.y > 2.f * leftTop.x);   // green (the image's top-right) on the left
  CHECK(rightTop.x > 2.f * rightTop.y);  // red wrapped around on the right

  doc["extensionsRequired"] = {"EXT_made_up"};
  std::ofstream(dir / "quad.gltf", std::ios::trunc) << doc.dump();
  try {
    parseScene(scene, opt);
    FAIL("no error");
  } catch (const SceneError& e) {
    CHECK(e.pointer() == "/shapes/0/file");
    CHECK_THAT(e.what(), Catch::Contains("/extensionsRequired: requires extension EXT_made_up"));
  }
  fs::remove_all(dir);
}

TEST_CASE("gltf: a public sample model shipped by Debian (assimp-testmodels: Khronos BoxTextured)", "[gltf][debian]") {
  // Debian's assimp-testmodels (deploy/deps.sh, full test suite) ships glTF 2.0 sample models. BoxTextured
  // is a unit cube whose every face maps the whole CesiumLogoFlat.png (u over [k, k + 1] with a
  // MIRRORED_REPEAT wrap, v clamped), a node matrix turning its +z face to +y. Seen straight down with
  // the sun overhead, each pixel of the top face is f(n, n) of its texel, linear in the base colour, so
  // the face's mean is the BRDF of the image's mean colour (read here independently of the renderer).
  const std::filesystem::path dir = "/usr/share/assimp/models/glTF2/BoxTextured-glTF";
  if (!std::filesystem::exists(dir / "BoxTextured.gltf")) {
    WARN("assimp-testmodels is not installed (deploy/deps.sh installs it for the full suite): skipped");
    return;
  }
  const Image tex = readImage(dir / "CesiumLogoFlat.png");
  Color mean(0.f);
  for (int y = 0; y < tex.height; ++y)
    for (int x = 0; x < tex.width; ++x) mean += tex.at(x, y);
  mean /= float(tex.pixelCount());
  std::string doc = topLit("BoxTextured.gltf");
  doc.replace(doc.find("\"height\": 2"), 11, "\"height\": 1");
  const test::Rendered r = test::renderDoc(doc, dir, "box_textured");
  Color got(0.f);
  for (int y = 0; y < 32; ++y)
    for (int x = 0; x < 32; ++x) got += r.at(x, y);
  got /= 1024.f;
  INFO("texture mean " << mean.x << " " << mean.y << " " << mean.z << "; face mean " << got.x << " " << got.y << " " << got.z);
  // The logo is not grey: a dropped texture (white) or a wrong channel order would fail per channel.
  CHECK(std::abs(mean.x - mean.z) > 0.05f);
  for (int k = 0; k < 3; ++k) CHECK(got[k] == Approx(specAtNormal(mean[k], 0.0, 1.0)).epsilon(0.02));
}
