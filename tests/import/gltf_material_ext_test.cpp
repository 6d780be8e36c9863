// The glTF material extensions Blender's exporter writes (issue 28): KHR_materials_ior, _specular,
// _transmission and _clearcoat, read from Blender 3.4 exports (tests/data/blender/make_blender_extensions.py)
// into the microfacet material's parameters, and each in a white furnace: a white sphere of the imported
// material in a uniform white environment renders 1 from centre to rim. Hand-edited files check the
// errors and the warnings for what is still ignored.
#include <catch2/catch.hpp>

#include <nlohmann/json.hpp>

#include <fstream>
#include <unistd.h>

#include "ImportTestUtil.h"
#include "renderer/core/Error.h"
#include "renderer/shading/Bsdf.h"

using namespace lucent;

namespace {

const auto kBlender = test::dataDir() / "blender";

std::string furnace(const std::string& file) {
  return R"({"film": {"width": 40, "height": 40},
    "camera": {"type": "orthographic", "position": [0, 0, 5], "look_at": [0, 0, 0], "up": [0, 1, 0], "height": 2.2},
    "render": {"spp": 32, "max_depth": 64, "seed": 5},
    "shapes": [{"type": "gltf", "file": ")" + file + R"("}],
    "lights": [{"type": "environment", "radiance": [1, 1, 1]}]})";
}

SceneDesc parseIn(const std::string& doc, const std::filesystem::path& dir) {
  ParseOptions opt;
  opt.base_dir = dir;
  return parseScene(doc, opt);
}

std::string warningsOf(const SceneDesc& d) {
  std::string all;
  for (const SceneWarning& w : d.warnings) all += w.message + "\n";
  return all;
}

// The disc's mean in 4 rings of its normalized radius (the sphere's tessellation is fine enough that
// its silhouette is within a pixel of the circle).
void checkFurnace(const test::Rendered& r, const char* what) {
  double sum[4] = {}, n[4] = {};
  for (int y = 0; y < 40; ++y)
    for (int x = 0; x < 40; ++x) {
      const double px = (x + 0.5) / 40 * 2.2 - 1.1, py = (y + 0.5) / 40 * 2.2 - 1.1;
      const double rho = std::sqrt(px * px + py * py);
      if (rho >= 0.97) continue;
      const int k = std::min(3, int(rho * 4));
      sum[k] += r.at(x, y).x, n[k] += 1;
    }
  for (int k = 0; k < 4; ++k) {
    INFO(what << " ring " << k << ": " << sum[k] / n[k]);
    CHECK(sum[k] / n[k] == Approx(1.0).margin(0.02));
  }
}

}  // namespace

TEST_CASE("gltf ext: Blender's KHR_materials_transmission and _ior: rough glass of ior 1.45", "[gltf][blender][energy]") {
  const std::string doc = furnace("ext_transmission.glb");
  const SceneDesc d = parseIn(doc, kBlender);
  REQUIRE(d.materials.size() == 1);
  const MaterialDesc& m = d.materials[0];
  CHECK(m.type == MaterialType::Microfacet);
  CHECK(m.transmission == 1.f);
  CHECK(m.ior == Approx(1.45f));
  CHECK(m.roughness == Approx(0.2f));
  const std::string all = warningsOf(d);
  INFO(all);
  CHECK(all.find("KHR_materials") == std::string::npos);
  checkFurnace(test::renderDoc(doc, kBlender, "ext_transmission"), "transmission");
}

TEST_CASE("gltf ext: Blender's KHR_materials_specular: Principled v1's F0 = 0.08 Specular", "[gltf][blender][energy]") {
  const std::string doc = furnace("ext_specular.glb");
  const SceneDesc d = parseIn(doc, kBlender);
  REQUIRE(d.materials.size() == 1);
  const MaterialDesc& m = d.materials[0];
  CHECK(m.ior == Approx(1.45f));
  CHECK(m.specular == 1.f);
  // The exporter writes specularColorFactor so that ((ior - 1) / (ior + 1))^2 times it is 0.08 x 0.8.
  const float f0 = sqr((m.ior - 1.f) / (m.ior + 1.f)) * m.specular_color.x;
  CHECK(f0 == Approx(0.064f).epsilon(1e-3));
  const Bsdf b = Bsdf::microfacet(MicrofacetParams{Color(1.f), m.roughness, 0.f, m.ior, m.specular, m.specular_color});
  CHECK(b.specularColor().x == Approx(0.064f).epsilon(1e-3));
  CHECK(warningsOf(d).find("KHR_materials") == std::string::npos);
  checkFurnace(test::renderDoc(doc, kBlender, "ext_specular"), "specular");
}

TEST_CASE("gltf ext: Blender's KHR_materials_clearcoat over a rough metal", "[gltf][blender][energy]") {
  const std::string doc = furnace("ext_clearcoat.glb");
  const SceneDesc d = parseIn(doc, kBlender);
  REQUIRE(d.materials.size() == 1);
  const MaterialDesc& m = d.materials[0];
  CHECK(m.clearcoat == 1.f);
  CHECK(m.clearcoat_roughness == Approx(0.1f));
  CHECK(m.metallic == 1.f);
  CHECK(warningsOf(d).find("KHR_materials") == std::string::npos);
  const test::Rendered r = test::renderDoc(doc, kBlender, "ext_clearcoat");
  checkFurnace(r, "clear coat");
}

TEST_CASE("gltf ext: bad values are errors at the file - the extensions' textures and volume are warnings",
          "[gltf][warnings]") {
  namespace fs = std::filesystem;
  const fs::path dir = fs::temp_directory_path() / ("lucent_gltf_ext_" + std::to_string(::getpid()));
  fs::create_directories(dir);
  nlohmann::json doc;
  std::ifstream(kBlender / "textured_quad_datauri.gltf") >> doc;
  nlohmann::json& mat = doc["materials"][0];
  mat["extensions"]["KHR_materials_clearcoat"] = {{"clearcoatFactor", 0.5}, {"clearcoatTexture", {{"index", 0}}}};
  mat["extensions"]["KHR_materials_transmission"] = {{"transmissionFactor", 0.25}, {"transmissionTexture", {{"index", 0}}}};
  mat["extensions"]["KHR_materials_volume"] = {{"thicknessFactor", 0.1}};
  doc["extensionsUsed"] = {"KHR_materials_clearcoat", "KHR_materials_transmission", "KHR_materials_volume"};
  std::ofstream(dir / "q.gltf") << doc.dump();
  const std::string scene = R"({"shapes": [{"type": "gltf", "file": "q.gltf"}]})";
  const SceneDesc d = parseIn(scene, dir);
  REQUIRE(d.materials.size() == 1);
  CHECK(d.materials[0].clearcoat == 0.5f);
  CHECK(d.materials[0].transmission == 0.25f);
  const std::string all = warningsOf(d);
  INFO(all);
  CHECK_THAT(all, Catch::Contains("KHR_materials_clearcoat/clearcoatTexture: ignored"));
  CHECK_THAT(all, Catch::Contains("KHR_materials_transmission/transmissionTexture: ignored"));
  CHECK_THAT(all, Catch::Contains("KHR_materials_volume: ignored"));
  CHECK_THAT(all, Catch::Contains("extension KHR_materials_volume is not supported"));
  CHECK(all.find("extension KHR_materials_clearcoat") == std::string::npos);

  for (const auto& [ext, key, value, message] :
       {std::tuple{"KHR_materials_ior", "ior", nlohmann::json(0.5), "KHR_materials_ior/ior: must be >= 1"},
        {"KHR_materials_specular", "specularFactor", nlohmann::json(2.0), "specularFactor: must be in [0, 1]"},
        {"KHR_materials_clearcoat", "clearcoatRoughnessFactor", nlohmann::json("rough"), "must be a number"},
        {"KHR_materials_transmission", "transmissionFactor", nlohmann::json(-0.1), "transmissionFactor: must be in"}}) {
    nlohmann::json bad = doc;
    bad["materials"][0]["extensions"] = {{ext, {{key, value}}}};
    std::ofstream(dir / "q.gltf", std::ios::trunc) << bad.dump();
    try {
      parseIn(scene, dir);
      FAIL("no error for " << ext << "/" << key);
    } catch (const SceneError& e) {
      CHECK(e.pointer() == "/shapes/0/file");
      CHECK_THAT(e.what(), Catch::Contains(message));
    }
  }
  fs::remove_all(dir);
}
