// OBJ + MTL import (renderer/geometry/ObjImport.cpp) and its use by the `obj` shape.
#include <catch2/catch.hpp>

#include "SceneTestUtil.h"
#include "renderer/geometry/MeshImport.h"

using namespace lucent;
using lucent::test::parseIn;
using lucent::test::TempDir;

TEST_CASE("importObj reads the hand-written crate", "[scene][obj]") {
  const auto file = lucent::test::scenesDir() / "models" / "crate.obj";
  const ImportedScene s = importObj(file);
  REQUIRE(s.materials.size() == 2);
  REQUIRE(s.meshes.size() == 3);
  // The tetrahedron has no usemtl: material -1, no normals or uvs, 4 shared vertices.
  const auto& tetra = s.meshes[0];
  CHECK(tetra.material == -1);
  CHECK(tetra.mesh.triangleCount() == 4);
  CHECK(tetra.mesh.positions.size() == 4);
  CHECK(!tetra.mesh.hasNormals());
  CHECK(!tetra.mesh.hasUvs());
  CHECK(tetra.mesh.positions[0] == Vec3(2, 0, 0));
  // The cube: four wood sides (quads triangulated), then the plastic top and bottom.
  const auto& wood = s.meshes[1];
  const auto& plastic = s.meshes[2];
  CHECK(s.materials.at(std::size_t(wood.material)).name == "wood");
  CHECK(s.materials.at(std::size_t(plastic.material)).name == "plastic");
  CHECK(wood.mesh.triangleCount() == 8);
  CHECK(plastic.mesh.triangleCount() == 4);
  CHECK(wood.mesh.positions.size() == 16);  // 4 sides x 4 corners: normals differ per side
  REQUIRE(wood.mesh.normals.size() == wood.mesh.positions.size());
  REQUIRE(wood.mesh.uvs.size() == wood.mesh.positions.size());
  // First wood face: v 8 (-0.5,0,0.5) with vt (0,0) and vn (0,0,1); OBJ's v=0 (bottom) becomes our v=1.
  CHECK(wood.mesh.positions[0] == Vec3(-0.5f, 0.f, 0.5f));
  CHECK(wood.mesh.normals[0] == Vec3(0, 0, 1));
  CHECK(wood.mesh.uvs[0] == Vec2(0, 1));
  const auto& wm = s.materials.at(std::size_t(wood.material));
  CHECK(wm.base_color == Color(0.8f));
  CHECK(wm.base_color_texture.image.file == (lucent::test::scenesDir() / "textures" / "wood.png").lexically_normal());
  const auto& pm = s.materials.at(std::size_t(plastic.material));
  CHECK(pm.specular == Color(0.3f));
  CHECK(pm.shininess == 80.f);
  CHECK(pm.base_color_texture.empty());
}

TEST_CASE("obj shapes: one ShapeDesc per sub-mesh, MTL materials appended", "[scene][obj]") {
  const SceneDesc d = loadSceneFile(lucent::test::scenesDir() / "obj_demo.json");
  // ground + 2 x (tetra, wood, plastic) + sky
  REQUIRE(d.shapes.size() == 8);
  CHECK(d.shapes[1].pointer == "/shapes/1");
  CHECK(d.shapes[3].pointer == "/shapes/1");
  CHECK(d.shapes[4].pointer == "/shapes/2");
  auto materialOf = [&](std::size_t shape) -> const MaterialDesc& { return d.materials.at(std::size_t(d.shapes[shape].material)); };
  CHECK(materialOf(1).name == "fallback");
  CHECK(materialOf(2).name == "/shapes/1/wood");
  CHECK(materialOf(2).type == MaterialType::Diffuse);
  CHECK(materialOf(2).albedo.kind == ColorDesc::Kind::Image);
  CHECK(materialOf(2).albedo.file == std::filesystem::weakly_canonical(lucent::test::scenesDir() / "textures" / "wood.png"));
  CHECK(materialOf(3).name == "/shapes/1/plastic");
  CHECK(materialOf(3).type == MaterialType::Phong);
  CHECK(materialOf(3).ks == Color(0.3f));
  CHECK(materialOf(6).name == "/shapes/2/plastic");
  // The second instance is scaled by 0.6, rotated and moved: its tetrahedron's first vertex (2,0,0).
  const Vec3 p = d.shapes[4].mesh.positions[0];
  const float a = glm::radians(-30.f);
  CHECK(p.x == Approx(1.2f * std::cos(a) - 1.2f).margin(1e-5));
  CHECK(p.z == Approx(-1.2f * std::sin(a) + 1.0f).margin(1e-5));
  CHECK(d.triangleCount() == 2 + 2 * 16 + 2);
}

// Zero vertex normals (`vn 0 0 0`, which exporters write for unset normals) are accepted as in JSON
// meshes: kept zero, so the renderer shades with the geometric normal; the other normals are made unit
// length. Without unitOrZero the import either rejected the file or normalized 0/0 into NaN.
TEST_CASE("OBJ zero normals are accepted and kept zero, the others made unit", "[scene][obj][degenerate]") {
  TempDir dir;
  const auto root = dir.path() / "root";
  dir.write("root/models/zn.obj", "v 0 0 0\nv 1 0 0\nv 0 1 0\nvn 0 0 0\nvn 0 0 5\nf 1//1 2//2 3//2\n");
  const SceneDesc d = parseIn(R"({"materials": {"w": {"type": "diffuse"}}, "shapes": [{"type": "obj", "material": "w", "file": "models/zn.obj"}]})", root);
  REQUIRE(d.shapes.size() == 1);
  const TriangleMesh& m = d.shapes[0].mesh;
  REQUIRE(m.hasNormals());
  bool sawZero = false, sawUnit = false;
  for (const Vec3& n : m.normals) {
    CHECK(isFinite(n));
    if (n == Vec3(0.f)) sawZero = true;
    if (n == Vec3(0, 0, 1)) sawUnit = true;
  }
  CHECK(sawZero);
  CHECK(sawUnit);
}

TEST_CASE("broken OBJ files are errors at the file pointer", "[scene][obj]") {
  TempDir dir;
  const auto root = dir.path() / "root";
  dir.write("outside.mtl", "newmtl x\nKd 1 0 0\n");
  dir.write("secret.png", "x");
  dir.write("root/models/oob.obj", "v 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 9\n");
  dir.write("root/models/escape.obj", "mtllib ../../outside.mtl\nv 0 0 0\nv 1 0 0\nv 0 1 0\nusemtl x\nf 1 2 3\n");
  dir.write("root/models/nomtl.obj", "mtllib missing.mtl\nv 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 3\n");
  dir.write("root/models/texesc.mtl", "newmtl t\nKd 1 1 1\nmap_Kd ../../secret.png\n");
  dir.write("root/models/texesc.obj", "mtllib texesc.mtl\nv 0 0 0\nv 1 0 0\nv 0 1 0\nusemtl t\nf 1 2 3\n");
  dir.write("root/models/bright.mtl", "newmtl b\nKd 2 1 1\n");
  dir.write("root/models/bright.obj", "mtllib bright.mtl\nv 0 0 0\nv 1 0 0\nv 0 1 0\nusemtl b\nf 1 2 3\n");
  dir.write("root/models/empty.obj", "# nothing\nv 0 0 0\n");
  dir.write("root/models/ok.obj", "v 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 3\n");
  auto doc = [](const std::string& file, const std::string& extra = "") {
    return R"({"materials": {"w": {"type": "diffuse"}}, "shapes": [{"type": "obj", "material": "w", "file": ")" + file +
           "\"" + extra + "}]}";
  };
  for (const char* f : {"models/oob.obj", "models/escape.obj", "models/nomtl.obj", "models/texesc.obj", "models/bright.obj",
                        "models/empty.obj"}) {
    INFO(f);
    try {
      (void)parseIn(doc(f), root);
      FAIL("no error");
    } catch (const SceneError& e) {
      INFO(e.what());
      CHECK(e.pointer() == "/shapes/0/file");
      CHECK(e.kind() == SceneError::Kind::Invalid);
    }
  }
  // The good one parses; with subdivide it is refined in object space; the triangle limit counts it.
  const SceneDesc ok = parseIn(doc("models/ok.obj", R"(, "subdivide": 1)"), root);
  CHECK(ok.triangleCount() == 4);
  ParseLimits lim;
  lim.max_triangles = 3;
  CHECK_THROWS_AS(parseIn(doc("models/ok.obj", R"(, "subdivide": 1)"), root, true, lim), SceneError);
  // Without loading assets the OBJ is not read (no shapes), but its path is still validated.
  CHECK(parseIn(doc("models/oob.obj"), root, false).shapes.empty());
  CHECK_THROWS_AS(parseIn(doc("../outside.mtl"), root, false), SceneError);
}
