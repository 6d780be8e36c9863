// Transform helpers and their use by the parser: order of composition, normals by the inverse transpose,
// winding under mirroring, sphere rules.
#include <catch2/catch.hpp>

#include "SceneTestUtil.h"
#include "renderer/geometry/Transform.h"

using namespace lucent;
using lucent::test::parseIn;

namespace {

bool near(const Vec3& a, const Vec3& b, float eps = 1e-5f) { return glm::length(a - b) <= eps; }

// One triangle (0,0,0), (1,0,0), (0,1,0) with the given transform list.
SceneDesc triangleWith(const std::string& transform, const std::string& extra = "") {
  return parseIn(R"({"materials": {"w": {"type": "diffuse"}}, "shapes": [{"type": "mesh", "material": "w",
      "positions": [0,0,0, 1,0,0, 0,1,0], "indices": [0,1,2])" + extra + R"(, "transform": )" + transform + "}]}",
                 {});
}

}  // namespace

TEST_CASE("elementary transforms", "[scene][transform]") {
  CHECK(near(transformPoint(translation({1, 2, 3}), Vec3(1, 1, 1)), Vec3(2, 3, 4)));
  CHECK(near(transformPoint(scaling({2, 3, 4}), Vec3(1, 1, 1)), Vec3(2, 3, 4)));
  CHECK(near(transformPoint(rotation({0, 0, 1}, 90), Vec3(1, 0, 0)), Vec3(0, 1, 0)));     // right-handed
  CHECK(near(transformPoint(rotation({0, 0, 5}, 90), Vec3(1, 0, 0)), Vec3(0, 1, 0)));     // axis is normalized
  CHECK(near(transformPoint(rotation({1, 0, 0}, 90), Vec3(0, 1, 0)), Vec3(0, 0, 1)));
  CHECK(near(transformVector(translation({5, 5, 5}), Vec3(1, 0, 0)), Vec3(1, 0, 0)));     // vectors ignore translation
  const DMat4 rows = fromRowMajor({1, 0, 0, 5, 0, 1, 0, 6, 0, 0, 1, 7, 0, 0, 0, 1});
  CHECK(near(transformPoint(rows, Vec3(1, 1, 1)), Vec3(6, 7, 8)));
  CHECK(isAffine(rows));
  CHECK(!isAffine(fromRowMajor({1, 0, 0, 0, 0, 1, 0, 0, 0, 0, 1, 0, 0, 0, 1, 0})));
}

TEST_CASE("uniformScaleFactor recognises similarities only", "[scene][transform]") {
  const DMat4 sim = then(then(scaling({3, 3, 3}), rotation({1, 2, 3}, 37)), translation({4, 5, 6}));
  REQUIRE(uniformScaleFactor(sim));
  CHECK(*uniformScaleFactor(sim) == Approx(3.0));
  REQUIRE(uniformScaleFactor(scaling({-2, 2, 2})));  // a mirror is still a similarity
  CHECK(*uniformScaleFactor(scaling({-2, 2, 2})) == Approx(2.0));
  CHECK(!uniformScaleFactor(scaling({1, 1.01, 1})));
  CHECK(!uniformScaleFactor(fromRowMajor({1, 0.2, 0, 0, 0, 1, 0, 0, 0, 0, 1, 0, 0, 0, 0, 1})));
}

TEST_CASE("a transform list applies in order", "[scene][transform]") {
  // translate then scale: (1,0,0) -> (2,0,0) -> (4,0,0). scale then translate: (2,0,0) -> (3,0,0).
  const auto ts = triangleWith(R"([{"translate": [1,0,0]}, {"scale": [2,2,2]}])");
  CHECK(near(ts.shapes[0].mesh.positions[1], Vec3(4, 0, 0)));
  const auto st = triangleWith(R"([{"scale": [2,2,2]}, {"translate": [1,0,0]}])");
  CHECK(near(st.shapes[0].mesh.positions[1], Vec3(3, 0, 0)));
  // rotate 90 about z then translate: (1,0,0) -> (0,1,0) -> (0,1,5).
  const auto rt = triangleWith(R"([{"rotate": {"axis": [0,0,1], "degrees": 90}}, {"translate": [0,0,5]}])");
  CHECK(near(rt.shapes[0].mesh.positions[1], Vec3(0, 1, 5)));
  // A row-major matrix equal to the same rotation then translation gives the same points.
  const auto mt = triangleWith(R"([{"matrix": [0,-1,0,0, 1,0,0,0, 0,0,1,5, 0,0,0,1]}])");
  for (int i = 0; i < 3; ++i) CHECK(near(mt.shapes[0].mesh.positions[std::size_t(i)], rt.shapes[0].mesh.positions[std::size_t(i)]));
  // The mesh is stored in world space.
  const auto tr = triangleWith(R"([{"translate": [10, 20, 30]}])");
  CHECK(near(tr.shapes[0].mesh.positions[0], Vec3(10, 20, 30)));
}

TEST_CASE("normals transform by the inverse transpose and are renormalized", "[scene][transform]") {
  // The triangle lies in z = 0; give it tilted normals n = (1, 1, 1)/sqrt(3) (a shading normal).
  const std::string normals = R"(, "normals": [1,1,1, 1,1,1, 1,1,1])";
  const auto d = triangleWith(R"([{"scale": [1, 4, 1]}])", normals);
  // Inverse transpose of diag(1, 4, 1) is diag(1, 1/4, 1): n -> (1, 0.25, 1), normalized.
  const Vec3 expected = glm::normalize(Vec3(1, 0.25f, 1));
  for (const auto& n : d.shapes[0].mesh.normals) CHECK(near(n, expected));
  // The geometric normal of a scaled plane stays perpendicular to the transformed normal's tangent plane:
  // transform a tangent t with n.t = 0, it stays perpendicular to the transformed normal.
  const DMat4 m = then(scaling({1, 4, 1}), rotation({0, 1, 0}, 30));
  const Vec3 n = glm::normalize(Vec3(1, 1, 1)), t = glm::normalize(Vec3(1, -1, 0));
  const Vec3 n2 = transformNormal(normalMatrix(m), n), t2 = transformVector(m, t);
  CHECK(std::abs(glm::dot(n2, t2)) < 1e-5f);
  CHECK(glm::length(n2) == Approx(1.f));
}

TEST_CASE("a mirroring transform flips the winding so geometric and shading normals agree", "[scene][transform]") {
  const std::string normals = R"(, "normals": [0,0,1, 0,0,1, 0,0,1])";
  for (const char* t : {R"([{"scale": [1, 1, -1]}])", R"([{"scale": [-1, 1, 1]}])", R"([{"scale": [2, 2, 2]}])"}) {
    INFO(t);
    const auto d = triangleWith(t, normals);
    const auto& m = d.shapes[0].mesh;
    const Vec3 g = glm::cross(m.positions[m.indices[1]] - m.positions[m.indices[0]],
                              m.positions[m.indices[2]] - m.positions[m.indices[0]]);
    CHECK(glm::dot(g, m.normals[0]) > 0.f);
  }
}

TEST_CASE("sphere transforms: centre moved, radius scaled uniformly, otherwise an error", "[scene][transform]") {
  auto sphere = [](const std::string& transform) {
    return parseIn(R"({"materials": {"w": {"type": "diffuse"}}, "shapes": [{"type": "sphere", "material": "w",
        "center": [1, 0, 0], "radius": 0.5, "transform": )" + transform + "}]}",
                   {});
  };
  const auto a = sphere(R"([{"scale": [3, 3, 3]}, {"rotate": {"axis": [0, 0, 1], "degrees": 90}}, {"translate": [0, 0, 2]}])");
  CHECK(near(a.shapes[0].center, Vec3(0, 3, 2)));
  CHECK(a.shapes[0].radius == Approx(1.5f));
  const auto b = sphere(R"([{"scale": [-2, 2, 2]}])");
  CHECK(near(b.shapes[0].center, Vec3(-2, 0, 0)));
  CHECK(b.shapes[0].radius == Approx(1.f));
  const auto c = sphere(R"([{"matrix": [2,0,0,1, 0,2,0,0, 0,0,2,0, 0,0,0,1]}])");
  CHECK(near(c.shapes[0].center, Vec3(3, 0, 0)));
  CHECK(c.shapes[0].radius == Approx(1.f));
  try {
    (void)sphere(R"([{"translate": [1, 1, 1]}, {"scale": [1, 1, 2]}])");
    FAIL("no error");
  } catch (const SceneError& e) {
    CHECK(e.pointer() == "/shapes/0/transform");
    CHECK(std::string(e.what()).find("uniform") != std::string::npos);
  }
}
