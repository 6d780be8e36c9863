#include <catch2/catch.hpp>

#include "TestMeshes.h"
#include "renderer/core/Error.h"
#include "renderer/geometry/Bezier.h"
#include "renderer/geometry/MeshProcessing.h"

using namespace lucent;

namespace {
// The tube as one welded surface: seam and cap vertices share positions with the body's.
std::size_t openEdgesWelded(const TriangleMesh& m) {
  const auto rep = weldByPosition(m.positions);
  std::vector<std::uint32_t> idx(m.indices.size());
  for (std::size_t i = 0; i < idx.size(); ++i) idx[i] = rep[m.indices[i]];
  return countOpenOrNonManifoldEdges(idx, m.positions.size());
}
}  // namespace

TEST_CASE("curve tube: counts, radius, outward normals, closed", "[curve]") {
  const std::vector<Vec3> cp{{0, 0, 0}, {1, 2, 0}, {3, -1, 1}, {4, 0, 0}};
  const int segments = 32, sides = 12;
  const float width = 0.2f;
  const TriangleMesh m = curveToMesh(cp, width, segments, sides);
  const std::size_t ringVerts = sides + 1;
  REQUIRE(m.positions.size() == (segments + 1) * ringVerts + 2 * (sides + 1));
  REQUIRE(m.triangleCount() == std::size_t(2 * segments * sides + 2 * sides));
  REQUIRE(m.normals.size() == m.positions.size());
  REQUIRE(m.uvs.size() == m.positions.size());
  for (int i = 0; i <= segments; ++i) {
    const float t = float(i) / segments;
    const Vec3 c = bezier::evaluate(cp, t), tan = bezier::tangent(cp, t);
    for (int j = 0; j < int(ringVerts); ++j) {
      const std::size_t v = std::size_t(i) * ringVerts + std::size_t(j);
      const Vec3 r = m.positions[v] - c;
      CHECK(glm::length(r) == Approx(width / 2).epsilon(1e-4));
      CHECK(std::abs(glm::dot(r, tan)) < 1e-4f);                         // ring is perpendicular to the curve
      CHECK(glm::dot(m.normals[v], r) > 0.99f * glm::length(r));         // outward unit normal
      CHECK(m.uvs[v].x == Approx(t));
    }
  }
  // Triangle winding agrees with the vertex normals (front faces outside).
  for (std::size_t f = 0; f < m.triangleCount(); ++f) {
    const Vec3 n = test::faceNormal(m, f);
    CHECK(glm::dot(n, m.normals[m.indices[3 * f]]) > 0.f);
  }
  CHECK(openEdgesWelded(m) == 0);  // watertight with its caps
}

TEST_CASE("curve frames do not twist: planar curve keeps a constant angle to the plane normal", "[curve]") {
  // For a planar curve the rotation-minimizing frame is the Frenet frame turned by a constant angle,
  // so the first ring vertex's direction keeps the same z component (z = plane normal) everywhere.
  const std::vector<Vec3> cp{{0, 0, 0}, {2, 3, 0}, {4, -3, 0}, {6, 3, 0}, {8, 0, 0}};
  const int segments = 200, sides = 8;
  const TriangleMesh m = curveToMesh(cp, 0.1f, segments, sides);
  const float z0 = m.normals[0].z;
  float worst = 0.f;
  for (int i = 0; i <= segments; ++i) worst = std::max(worst, std::abs(m.normals[std::size_t(i) * (sides + 1)].z - z0));
  CHECK(worst < 2e-3f);
  // Along a helix-like space curve: consecutive frames rotate little (no flips).
  const std::vector<Vec3> h{{1, 0, 0}, {1, 1, 0.5f}, {-1, 1, 1}, {-1, -1, 1.5f}, {1, -1, 2}, {1, 0, 2.5f}};
  const TriangleMesh mh = curveToMesh(h, 0.1f, 400, 6);
  for (int i = 0; i < 400; ++i)
    CHECK(glm::dot(mh.normals[std::size_t(i) * 7], mh.normals[std::size_t(i + 1) * 7]) > 0.99f);
}

TEST_CASE("curve tube is robust for straight and degenerate control polygons", "[curve]") {
  // Straight line with collinear interior points: every vertex at the radius from the axis.
  const TriangleMesh s = curveToMesh({{0, 0, 0}, {0, 0, 1}, {0, 0, 3}}, 1.f, 10, 8);
  for (std::size_t v = 0; v < 11 * 9; ++v) {
    const Vec3 p = s.positions[v];
    CHECK(std::hypot(p.x, p.y) == Approx(0.5f).epsilon(1e-5));
    CHECK(isFinite(s.normals[v]));
  }
  // Repeated end control points (zero first derivative at both ends).
  const TriangleMesh r = curveToMesh({{0, 0, 0}, {0, 0, 0}, {1, 1, 0}, {2, 0, 0}, {2, 0, 0}}, 0.1f, 16, 6);
  for (const Vec3& p : r.positions) CHECK(isFinite(p));
  for (const Vec3& n : r.normals) CHECK(glm::length(n) == Approx(1.f).epsilon(1e-4));
  CHECK(openEdgesWelded(r) == 0);
  // Invalid input.
  CHECK_THROWS_AS(curveToMesh({{1, 1, 1}, {1, 1, 1}, {1, 1, 1}}, 0.1f, 8), Error);  // no length
  CHECK_THROWS_AS(curveToMesh({{0, 0, 0}}, 0.1f, 8), Error);
  CHECK_THROWS_AS(curveToMesh({{0, 0, 0}, {1, 0, 0}}, 0.f, 8), Error);
  CHECK_THROWS_AS(curveToMesh({{0, 0, 0}, {1, 0, 0}}, 0.1f, 0), Error);
  CHECK_THROWS_AS(curveToMesh({{0, 0, 0}, {1, 0, 0}}, 0.1f, 8, 2), Error);
  CHECK_THROWS_AS(curveToMesh({{0, 0, 0}, {kInfinity, 0, 0}}, 0.1f, 8), Error);
}
