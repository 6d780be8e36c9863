// The `gltf` shape extension: importGltf (geometry's) wired into the parser, PBR -> microfacet mapping.
#include <catch2/catch.hpp>

#include "SceneTestUtil.h"

using namespace lucent;
using lucent::test::parseIn;
using lucent::test::TempDir;

namespace {

// One triangle (0,0,0), (1,0,0), (0,1,0) under a node translated by (0,0,-2); `material` is the
// primitive's material member (or empty for none).
std::string triangleGltf(const std::string& material, const std::string& materials) {
  return R"({"asset": {"version": "2.0"}, "scene": 0, "scenes": [{"nodes": [0]}],
    "nodes": [{"mesh": 0, "translation": [0, 0, -2]}],
    "meshes": [{"primitives": [{"attributes": {"POSITION": 0}, "indices": 1)" + material + R"(}]}],
    "buffers": [{"byteLength": 44, "uri": "data:application/octet-stream;base64,AAAAAAAAAAAAAAAAAACAPwAAAAAAAAAAAAAAAAAAgD8AAAAAAAABAAIAAAA="}],
    "bufferViews": [{"buffer": 0, "byteOffset": 0, "byteLength": 36}, {"buffer": 0, "byteOffset": 36, "byteLength": 6}],
    "accessors": [{"bufferView": 0, "componentType": 5126, "count": 3, "type": "VEC3", "min": [0,0,0], "max": [1,1,0]},
                  {"bufferView": 1, "componentType": 5123, "count": 3, "type": "SCALAR"}])" +
         materials + "}";
}

}  // namespace

TEST_CASE("gltf shapes: PBR materials become microfacet, node and shape transforms compose", "[scene][gltf]") {
  TempDir dir;
  dir.write("tri.gltf", triangleGltf(R"(, "material": 0)", R"(, "materials": [{"name": "paint",
      "pbrMetallicRoughness": {"baseColorFactor": [0.5, 0.6, 0.7, 1], "metallicFactor": 0.25, "roughnessFactor": 0.75}}])"));
  const SceneDesc d = parseIn(R"({"shapes": [{"type": "gltf", "file": "tri.gltf", "transform": [{"translate": [1, 0, 0]}]}]})",
                              dir.path());
  REQUIRE(d.shapes.size() == 1);
  const auto& s = d.shapes[0];
  CHECK(s.pointer == "/shapes/0");
  REQUIRE(s.mesh.positions.size() == 3);
  CHECK(glm::length(s.mesh.positions[1] - Vec3(2, 0, -2)) < 1e-5f);  // node (0,0,-2) then shape (1,0,0)
  const auto& m = d.materials.at(std::size_t(s.material));
  CHECK(m.name == "/shapes/0/paint");
  CHECK(m.type == MaterialType::Microfacet);
  CHECK(m.albedo.value.x == Approx(0.5f));
  CHECK(m.albedo.value.z == Approx(0.7f));
  CHECK(m.metallic == Approx(0.25f));
  CHECK(m.roughness == Approx(0.75f));
}

TEST_CASE("gltf primitives without a material need the shape's fallback", "[scene][gltf]") {
  TempDir dir;
  dir.write("bare.gltf", triangleGltf("", ""));
  try {
    (void)parseIn(R"({"shapes": [{"type": "gltf", "file": "bare.gltf"}]})", dir.path());
    FAIL("no error");
  } catch (const SceneError& e) {
    CHECK(e.pointer() == "/shapes/0/material");
  }
  const SceneDesc d = parseIn(R"({"materials": {"w": {"type": "diffuse"}}, "shapes": [{"type": "gltf", "file": "bare.gltf", "material": "w"}]})",
                              dir.path());
  REQUIRE(d.shapes.size() == 1);
  CHECK(d.materials.at(std::size_t(d.shapes[0].material)).name == "w");
  // A broken file is an error at the file pointer, not a crash.
  dir.write("broken.gltf", "{\"asset\": {\"version\": \"2.0\"}, \"meshes\": [{\"primitives\": [{\"attributes\": {\"POSITION\": 7}}]}]}");
  try {
    (void)parseIn(R"({"materials": {"w": {"type": "diffuse"}}, "shapes": [{"type": "gltf", "file": "broken.gltf", "material": "w"}]})",
                  dir.path());
    FAIL("no error");
  } catch (const SceneError& e) {
    CHECK(e.pointer() == "/shapes/0/file");
  }
}
