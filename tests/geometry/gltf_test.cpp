#include <catch2/catch.hpp>

#include <fstream>

#include "renderer/core/Error.h"
#include "renderer/geometry/MeshImport.h"

using namespace lucent;

namespace {
const std::filesystem::path kData = std::filesystem::path(LUCENT_TEST_DATA_DIR) / "gltf";

void checkQuad(const ImportedScene& s) {
  // Only the default scene's node chain parent(T R S) -> quad(matrix); the LINES primitive is skipped.
  REQUIRE(s.meshes.size() == 1);
  const TriangleMesh& m = s.meshes[0].mesh;
  CHECK(s.meshes[0].material == 0);
  // world = T(1,2,3) Rz(90) S(2) T(0,0,-1): (x, y, 0) -> (1 - 2y, 2 + 2x, 1).
  const std::vector<Vec3> expected{{2, 1, 1}, {2, 3, 1}, {0, 3, 1}, {0, 1, 1}};
  REQUIRE(m.positions.size() == 4);
  for (std::size_t i = 0; i < 4; ++i) CHECK(glm::length(m.positions[i] - expected[i]) < 1e-5f);
  CHECK(m.indices == std::vector<std::uint32_t>{0, 1, 2, 0, 2, 3});
  REQUIRE(m.normals.size() == 4);
  for (const Vec3& n : m.normals) CHECK(glm::length(n - Vec3(0, 0, 1)) < 1e-6f);
  REQUIRE(m.uvs.size() == 4);
  CHECK(m.uvs[0] == Vec2(0, 1));
  CHECK(m.uvs[1] == Vec2(1, 1));
  CHECK(m.uvs[2] == Vec2(1, 0));
  CHECK(m.uvs[3] == Vec2(0, 0));
  REQUIRE(s.materials.size() == 1);
  const ImportedMaterial& mat = s.materials[0];
  CHECK(mat.name == "checker");
  CHECK(mat.is_pbr);
  CHECK(glm::length(mat.base_color - Color(0.8f, 0.6f, 0.4f)) < 1e-6f);
  CHECK(mat.roughness == Approx(0.5f));
  CHECK(mat.metallic == Approx(0.25f));
  CHECK(glm::length(mat.emission - Color(0.1f, 0.2f, 0.3f)) < 1e-6f);
  CHECK(mat.base_color_texture.image.file.is_absolute());
  CHECK(!mat.base_color_texture.image.embedded());
  CHECK(std::filesystem::equivalent(mat.base_color_texture.image.file, kData / "quad_basecolor.png"));
  bool skippedLines = false;
  for (const std::string& w : s.warnings) skippedLines |= w.find("mode 1") != std::string::npos;
  CHECK(skippedLines);
}
}  // namespace

TEST_CASE("gltf: textured quad with a node hierarchy (.gltf + .bin)", "[gltf]") { checkQuad(importGltf(kData / "quad.gltf")); }

TEST_CASE("gltf: the same quad as a binary .glb", "[gltf]") { checkQuad(importGltf(kData / "quad.glb")); }

TEST_CASE("gltf: errors carry the file and tinygltf's message", "[gltf]") {
  const auto dir = std::filesystem::temp_directory_path() / "lucent_gltf_test";
  std::filesystem::create_directories(dir);
  try {
    importGltf(dir / "missing.gltf");
    FAIL("no exception");
  } catch (const Error& e) {
    CHECK(std::string(e.what()).find("missing.gltf") != std::string::npos);
  }
  {
    std::ofstream(dir / "broken.gltf") << "{ \"asset\": { \"version\": \"2.0\" }, \"meshes\": [ ";
  }
  CHECK_THROWS_AS(importGltf(dir / "broken.gltf"), Error);
  // Valid JSON, but an accessor that runs past its buffer.
  {
    std::ofstream(dir / "short.gltf")
        << R"({"asset":{"version":"2.0"},"scenes":[{"nodes":[0]}],"nodes":[{"mesh":0}],
              "meshes":[{"primitives":[{"attributes":{"POSITION":0}}]}],
              "buffers":[{"byteLength":12,"uri":"data:application/octet-stream;base64,AAAAAAAAAAAAAAAA"}],
              "bufferViews":[{"buffer":0,"byteLength":12}],
              "accessors":[{"bufferView":0,"componentType":5126,"count":3,"type":"VEC3"}]})";
  }
  try {
    importGltf(dir / "short.gltf");
    FAIL("no exception");
  } catch (const Error& e) {
    CHECK(std::string(e.what()).find("past the end") != std::string::npos);
  }
  CHECK_THROWS_AS(importGltf(dir / "wrong.extension"), Error);
  std::filesystem::remove_all(dir);
}

TEST_CASE("gltf: non-indexed triangle strips and mirrored nodes", "[gltf]") {
  const auto dir = std::filesystem::temp_directory_path() / "lucent_gltf_test2";
  std::filesystem::create_directories(dir);
  // 4 float3 positions (0,0,0) (1,0,0) (0,1,0) (1,1,0) in a data URI, drawn as a strip, under a node
  // with scale (-1, 1, 1): the winding must be flipped so the faces still face +z.
  {
    std::ofstream(dir / "strip.gltf")
        << R"({"asset":{"version":"2.0"},"scene":0,"scenes":[{"nodes":[0]}],"nodes":[{"mesh":0,"scale":[-1,1,1]}],
              "meshes":[{"primitives":[{"attributes":{"POSITION":0},"mode":5}]}],
              "buffers":[{"byteLength":48,"uri":"data:application/octet-stream;base64,AAAAAAAAAAAAAAAAAACAPwAAAAAAAAAAAAAAAAAAgD8AAAAAAACAPwAAgD8AAAAA"}],
              "bufferViews":[{"buffer":0,"byteLength":48}],
              "accessors":[{"bufferView":0,"componentType":5126,"count":4,"type":"VEC3"}]})";
  }
  const ImportedScene s = importGltf(dir / "strip.gltf");
  REQUIRE(s.meshes.size() == 1);
  const TriangleMesh& m = s.meshes[0].mesh;
  CHECK(s.meshes[0].material == -1);
  REQUIRE(m.triangleCount() == 2);
  CHECK(m.positions[1] == Vec3(-1, 0, 0));
  for (std::size_t f = 0; f < 2; ++f) {
    const Vec3 &a = m.positions[m.indices[3 * f]], &b = m.positions[m.indices[3 * f + 1]], &c = m.positions[m.indices[3 * f + 2]];
    // The strip faces +z; a mirror in x leaves the plane's front side at +z, which only holds with
    // the winding reversed (glTF: negative determinant flips the winding).
    CHECK(glm::cross(b - a, c - a).z > 0.f);
  }
  std::filesystem::remove_all(dir);
}
