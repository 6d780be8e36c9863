// Scenes rendered through an "assets" manifest: the files a scene references (a glTF with its .bin and
// PNG; an OBJ with its MTL and a texture one folder up) are read from stored blobs, paths without an
// extension, and the image is the one the scene's folder gives, bit for bit, texture and all.
#include <catch2/catch.hpp>

#include <cstdio>
#include <fstream>
#include <random>

#include "ImportTestUtil.h"

using namespace lucent;
namespace fs = std::filesystem;

namespace {

struct Folder {
  fs::path path;
  Folder() {
    std::random_device rd;
    path = fs::temp_directory_path() / ("lucent-manifest-" + std::to_string(rd()) + std::to_string(rd()));
    fs::create_directories(path);
  }
  ~Folder() {
    std::error_code ec;
    fs::remove_all(path, ec);
  }
};

// Seen from above (orthographic, up = -z), the XZ square [-1, 1]^2 shows its texture upright.
std::string quadScene(const std::string& shape, const std::string& assets) {
  return R"({)" + (assets.empty() ? std::string() : "\"assets\": " + assets + ",") + R"(
    "film": {"width": 32, "height": 32},
    "camera": {"type": "orthographic", "position": [0, 5, 0], "look_at": [0, 0, 0], "up": [0, 0, -1], "height": 2},
    "render": {"mode": "path", "spp": 64, "max_depth": 2, "seed": 3},
    "materials": {"fallback": {"type": "diffuse"}},
    "shapes": [)" + shape + R"(],
    "lights": [{"type": "environment", "radiance": [1, 1, 1]},
               {"type": "directional", "direction": [0, -1, 0], "irradiance": [1, 1, 1]}]})";
}

// The quadrants image: top-left red, top-right green, bottom-left blue, bottom-right white.
void checkQuadrants(const test::Rendered& r) {
  const Color red = r.at(8, 8), green = r.at(24, 8), blue = r.at(8, 24), white = r.at(24, 24);
  INFO("red " << red.x << " " << red.y << " " << red.z << "; green " << green.x << " " << green.y << " " << green.z
              << "; blue " << blue.x << " " << blue.y << " " << blue.z << "; white " << white.x);
  const float hi = white.x, lo = red.y;
  CHECK(hi - lo > 0.5f);
  for (float v : {red.x, green.y, blue.z, white.y, white.z}) CHECK(std::abs(v - hi) < 0.05f * hi);
  for (float v : {red.z, green.x, green.z, blue.x, blue.y}) CHECK(std::abs(v - lo) < 0.05f * hi);
}

test::Rendered renderWith(const std::string& doc, const ParseOptions& opt, const std::string& png) {
  auto scene = std::make_shared<const SceneDesc>(parseScene(doc, opt));
  RenderSession session(scene);
  StopToken stop;
  render(session, {}, stop);
  test::Rendered r{session.film().resolve()};
  if (const char* dir = std::getenv("LUCENT_TEST_PNG_DIR")) writeImageAtomic(fs::path(dir) / (png + ".png"), r.image);
  return r;
}

// Renders `shape` from the folder, then through a manifest of its files copied to blobs/<digest>.
void renderBothWays(const Folder& f, const std::string& shape, const std::string& name) {
  std::ofstream(f.path / "root" / "scene.json") << quadScene(shape, "");
  ParseOptions folder;
  folder.base_dir = f.path / "root";
  const test::Rendered a = renderWith(quadScene(shape, ""), folder, name + "_folder");
  checkQuadrants(a);

  const fs::path blobs = f.path / "blobs";
  fs::create_directories(blobs);
  std::string manifest = "{";
  int i = 0;
  for (const SceneFile& s : sceneFiles(f.path / "root" / "scene.json")) {
    char digest[65];
    std::snprintf(digest, sizeof digest, "%064x", 0x5eed00 + i++);
    fs::copy_file(s.path, blobs / digest, fs::copy_options::overwrite_existing);
    manifest += std::string(manifest.size() > 1 ? ", " : "") + "\"" + s.name + "\": \"sha256:" + digest + "\"";
  }
  manifest += "}";
  INFO(manifest);
  ParseOptions stored;  // no base_dir: nothing but the blobs
  stored.blob_path = [&](std::string_view d) -> std::optional<fs::path> {
    const fs::path p = blobs / std::string(d);
    return fs::exists(p) ? std::optional<fs::path>(p) : std::nullopt;
  };
  const test::Rendered b = renderWith(quadScene(shape, manifest), stored, name + "_manifest");
  REQUIRE(a.image.rgb.size() == b.image.rgb.size());
  CHECK(a.image.rgb == b.image.rgb);
}

}  // namespace

TEST_CASE("manifest: a glTF with its .bin and PNG renders from extensionless blobs", "[manifest]") {
  Folder f;
  const fs::path src = test::dataDir() / "blender" / "textured_quad_files";
  fs::create_directories(f.path / "root" / "models");
  for (const char* n : {"textured_quad.gltf", "textured_quad.bin", "quadrants.png"})
    fs::copy_file(src / n, f.path / "root" / "models" / n);
  renderBothWays(f, R"({"type": "gltf", "file": "models/textured_quad.gltf"})", "manifest_gltf");
}

TEST_CASE("manifest: an OBJ with its MTL and a texture one folder up renders from extensionless blobs",
          "[manifest]") {
  Folder f;
  fs::create_directories(f.path / "root" / "models");
  fs::create_directories(f.path / "root" / "textures");
  fs::copy_file(test::dataDir() / "blender" / "textured_quad_files" / "quadrants.png",
                f.path / "root" / "textures" / "quadrants.png");
  // The XZ square facing +y; OBJ's v = 0 is the image's bottom edge, at +z.
  std::ofstream(f.path / "root" / "models" / "quad.obj")
      << "mtllib quad.mtl\nv -1 0 1\nv 1 0 1\nv 1 0 -1\nv -1 0 -1\nvt 0 0\nvt 1 0\nvt 1 1\nvt 0 1\nvn 0 1 0\n"
         "usemtl quadrants\nf 1/1/1 2/2/1 3/3/1 4/4/1\n";
  std::ofstream(f.path / "root" / "models" / "quad.mtl") << "newmtl quadrants\nKd 1 1 1\nmap_Kd ..\\textures\\quadrants.png\n";
  renderBothWays(f, R"({"type": "obj", "file": "models/quad.obj", "material": "fallback"})", "manifest_obj");
}
