// Every example scene in scenes/ parses, and the ones others' tests rely on have the expected content.
#include <catch2/catch.hpp>

#include <fstream>
#include <sstream>

#include "SceneTestUtil.h"

using namespace lucent;

TEST_CASE("every example scene parses", "[scene][examples]") {
  int count = 0;
  for (const auto& entry : std::filesystem::directory_iterator(lucent::test::scenesDir())) {
    if (entry.path().extension() != ".json") continue;
    INFO(entry.path());
    CHECK_NOTHROW(loadSceneFile(entry.path()));
    ++count;
  }
  CHECK(count >= 5);
}

TEST_CASE("the Cornell box", "[scene][examples]") {
  const SceneDesc d = loadSceneFile(lucent::test::scenesDir() / "cornell.json");
  CHECK(d.film.width == 256);
  CHECK(d.film.height == 256);
  CHECK(d.render.mode == RenderMode::Path);
  CHECK(d.render.spp == 64);
  CHECK(d.render.max_depth == 64);
  // The classic geometry: 5 walls (the ceiling closed) + the lamp + 2 blocks of 5 quads.
  CHECK(d.shapes.size() == 16);
  CHECK(d.triangleCount() == 16 * 2);
  int emissive = 0;
  for (const auto& s : d.shapes)
    if (d.materials.at(std::size_t(s.material)).isEmissive()) {
      ++emissive;
      CHECK_FALSE(d.materials.at(std::size_t(s.material)).two_sided);
      // One unit below the closed ceiling (y = 555), emitting downward only: every triangle's
      // counter-clockwise normal is -y (CONTRACT §2).
      for (const auto& p : s.mesh.positions) CHECK(p.y == 554.f);
      for (std::size_t t = 0; t < s.mesh.triangleCount(); ++t) {
        const Vec3 a = s.mesh.positions[s.mesh.indices[3 * t]], b = s.mesh.positions[s.mesh.indices[3 * t + 1]],
                   c = s.mesh.positions[s.mesh.indices[3 * t + 2]];
        CHECK(glm::cross(b - a, c - a).y < 0.f);
      }
    }
  CHECK(emissive == 1);
  // Everything inside the box's bounds, camera outside looking in along +z.
  for (const auto& s : d.shapes)
    for (const auto& p : s.mesh.positions) {
      CHECK(p.x >= 0.f);
      CHECK(p.x <= 555.f);
      CHECK(p.y >= 0.f);
      CHECK(p.y <= 555.f);
      CHECK(p.z >= 0.f);
      CHECK(p.z <= 555.f);
    }
  CHECK(d.camera.position.z < 0.f);
  CHECK(d.camera.look_at.z > d.camera.position.z);
}

TEST_CASE("the materials, textured, raster and obj demos", "[scene][examples]") {
  const auto dir = lucent::test::scenesDir();
  const SceneDesc m = loadSceneFile(dir / "materials.json");
  bool mirror = false, glass = false, metal = false;
  for (const auto& mat : m.materials) {
    mirror = mirror || mat.type == MaterialType::Mirror;
    glass = glass || (mat.type == MaterialType::Dielectric && mat.ior == 1.5f);
    metal = metal || (mat.type == MaterialType::Microfacet && mat.roughness == Approx(0.3f) && mat.metallic == 1.f);
  }
  CHECK(mirror);
  CHECK(glass);
  CHECK(metal);
  const SceneDesc t = loadSceneFile(dir / "textured.json");
  bool image = false, trilinearChecker = false;
  for (const auto& mat : t.materials) {
    image = image || (mat.albedo.kind == ColorDesc::Kind::Image && std::filesystem::exists(mat.albedo.file));
    trilinearChecker = trilinearChecker ||
                       (mat.albedo.kind == ColorDesc::Kind::Checker && mat.albedo.filter == TextureFilter::Trilinear);
  }
  CHECK(image);
  CHECK(trilinearChecker);
  const SceneDesc r = loadSceneFile(dir / "raster_demo.json");
  CHECK(r.render.mode == RenderMode::Raster);
  CHECK(r.render.msaa == 4);
  CHECK(r.render.shading == ShadingFrequency::Phong);
  const SceneDesc o = loadSceneFile(dir / "obj_demo.json");
  CHECK(o.shapes.size() == 8);
}

TEST_CASE("the fuzz corpus never crashes the parser", "[scene][fuzz]") {
  // Replays tests/fuzz/corpus/scene/ through parseScene: each input either parses or throws SceneError.
  const auto corpus = lucent::test::sourceDir() / "tests" / "fuzz" / "corpus" / "scene";
  REQUIRE(std::filesystem::is_directory(corpus));
  int n = 0;
  for (const auto& entry : std::filesystem::directory_iterator(corpus)) {
    std::ifstream in(entry.path(), std::ios::binary);
    std::stringstream ss;
    ss << in.rdbuf();
    ParseOptions opt;
    opt.base_dir = corpus;
    opt.load_assets = false;
    INFO(entry.path());
    try {
      (void)parseScene(ss.str(), opt);
    } catch (const SceneError&) {
    }
    ++n;
  }
  CHECK(n >= 5);
}

TEST_CASE("loadSceneFile errors", "[scene][examples]") {
  lucent::test::TempDir dir;
  CHECK_THROWS_AS(loadSceneFile(dir.path() / "missing.json"), SceneError);
  const auto big = dir.write("big.json", "{\"description\": \"" + std::string(200, 'x') + "\"}");
  ParseLimits lim;
  lim.max_bytes = 100;
  try {
    (void)loadSceneFile(big, lim);
    FAIL("no error");
  } catch (const SceneError& e) {
    CHECK(e.kind() == SceneError::Kind::TooLarge);
  }
  // Relative files resolve against the scene file's folder.
  dir.write("sub/t.png", "x");
  const auto f = dir.write("sub/scene.json", R"({"materials": {"t": {"type": "diffuse", "albedo": {"file": "t.png"}}}})");
  const SceneDesc d = loadSceneFile(f);
  CHECK(d.base_dir == std::filesystem::weakly_canonical(dir.path() / "sub"));
  CHECK(d.materials.at(0).albedo.file == std::filesystem::weakly_canonical(dir.path() / "sub" / "t.png"));
}
