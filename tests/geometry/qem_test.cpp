#include <catch2/catch.hpp>

#include "TestMeshes.h"
#include "renderer/core/Error.h"
#include "renderer/geometry/MeshProcessing.h"

using namespace lucent;

namespace {

// Euler characteristic V - E + F of the mesh as indexed (2 for a closed genus-0 surface).
long euler(const TriangleMesh& m) {
  const EdgeTable e = buildEdgeTable(m.indices, m.positions.size());
  return long(m.positions.size()) - long(e.edgeCount()) + long(m.triangleCount());
}

// Every simplified face must face the same way as the original surface where it lies.
std::size_t flippedFaces(const TriangleMesh& simplified, const TriangleMesh& original) {
  std::size_t flipped = 0;
  for (std::size_t f = 0; f < simplified.triangleCount(); ++f) {
    const Vec3 n = test::faceNormal(simplified, f);
    const DVec3 c = (DVec3(simplified.positions[simplified.indices[3 * f]]) + DVec3(simplified.positions[simplified.indices[3 * f + 1]]) +
                     DVec3(simplified.positions[simplified.indices[3 * f + 2]])) / 3.0;
    std::size_t nearest = 0;
    test::distanceToMesh(c, original, &nearest);
    if (!(glm::dot(n, test::faceNormal(original, nearest)) > 0.f)) ++flipped;
  }
  return flipped;
}

}  // namespace

TEST_CASE("qem: sphere hits the face target within a Hausdorff bound, stays closed", "[qem]") {
  const TriangleMesh sphere = test::icosphere(4);  // 5120 faces, unit radius
  for (float keep : {0.5f, 0.1f, 0.03f}) {
    const TriangleMesh s = simplifyQem(sphere, keep);
    const auto target = std::size_t(std::llround(keep * 5120.0));
    // A closed mesh loses two faces per collapse: an odd target is met to within one face.
    CHECK(s.triangleCount() >= target);
    CHECK(s.triangleCount() <= target + 1);
    CHECK(countOpenOrNonManifoldEdges(s.indices, s.positions.size()) == 0);
    CHECK(euler(s) == 2);
    CHECK(flippedFaces(s, sphere) == 0);
    // Bound: a sphere tessellated with this many faces deviates by about the sagitta l^2 / 8.
    const double h = test::hausdorff(s, sphere, 800);
    const double edge = std::sqrt(4 * 3.14159 / double(target) * 4 / std::sqrt(3.0));
    INFO("keep " << keep << " hausdorff " << h << " edge " << edge);
    CHECK(h < 0.5 * edge * edge);
  }
}

TEST_CASE("qem: noisy bunny-like blob keeps its shape", "[qem]") {
  const TriangleMesh blob = test::noisyBlob(4);  // 5120 faces with ears, a tail and noise
  const TriangleMesh s = simplifyQem(blob, 0.15f);
  CHECK(s.triangleCount() == 768);
  CHECK(countOpenOrNonManifoldEdges(s.indices, s.positions.size()) == 0);
  CHECK(euler(s) == 2);
  CHECK(flippedFaces(s, blob) == 0);
  const double h = test::hausdorff(s, blob, 1500);
  INFO("hausdorff " << h);
  CHECK(h < 0.04);  // blob is ~2.5 units across: < 2 % of its size
  // The volume-like measure (area) is close to the original.
  CHECK(test::surfaceArea(s) == Approx(test::surfaceArea(blob)).epsilon(0.03));
}

TEST_CASE("qem: open grid keeps its boundary and carries uvs", "[qem]") {
  TriangleMesh g = test::grid(24);  // 1152 faces on the unit square, boundary = the square
  const TriangleMesh s = simplifyQem(g, 0.2f);
  CHECK(s.triangleCount() == std::size_t(std::llround(0.2 * 1152)));
  CHECK(test::surfaceArea(s) == Approx(1.0).epsilon(1e-4));  // no boundary erosion or fold-over
  const EdgeTable e = buildEdgeTable(s.indices, s.positions.size());
  for (std::size_t i = 0; i < e.edgeCount(); ++i) {
    REQUIRE(e.faceCount[i] <= 2);
    if (e.faceCount[i] != 1) continue;
    for (std::uint32_t v : {e.edgeV0[i], e.edgeV1[i]}) {
      const Vec3 p = s.positions[v];
      const float d = std::min({std::abs(p.x), std::abs(p.y), std::abs(1 - p.x), std::abs(1 - p.y)});
      CHECK(d < 1e-5f);  // boundary vertices stay on the square
    }
  }
  REQUIRE(s.uvs.size() == s.positions.size());
  // uv = (x, y) is linear on the plane, so carrying it along collapsed edges keeps it exact.
  for (std::size_t v = 0; v < s.positions.size(); ++v) CHECK(glm::length(s.uvs[v] - Vec2(s.positions[v])) < 1e-4f);
  for (std::size_t f = 0; f < s.triangleCount(); ++f) CHECK(test::faceNormal(s, f).z > 0.f);
}

TEST_CASE("qem: normals are recomputed and input is validated", "[qem]") {
  TriangleMesh sphere = test::icosphere(3);
  sphere.normals = sphere.positions;
  const TriangleMesh s = simplifyQem(sphere, 0.25f);
  REQUIRE(s.normals.size() == s.positions.size());
  for (std::size_t v = 0; v < s.positions.size(); ++v) {
    CHECK(glm::length(s.normals[v]) == Approx(1.f).epsilon(1e-5));
    CHECK(glm::dot(s.normals[v], glm::normalize(s.positions[v])) > 0.98f);
  }
  CHECK(simplifyQem(sphere, 1.f).indices == sphere.indices);
  CHECK_THROWS_AS(simplifyQem(sphere, 0.f), Error);
  CHECK_THROWS_AS(simplifyQem(sphere, 1.5f), Error);
  CHECK_THROWS_AS(simplifyQem(sphere, std::nanf("")), Error);
  // A tetrahedron cannot lose a face and stay a closed manifold: it is returned unchanged.
  const TriangleMesh t = simplifyQem(test::tetrahedron(), 0.5f);
  CHECK(t.triangleCount() == 4);
  // Non-manifold "book" edge: no crash, the non-manifold edge survives.
  TriangleMesh book;
  book.positions = {{0, 0, 0}, {1, 0, 0}, {0.5f, 1, 0}, {0.5f, -1, 0}, {0.5f, 0, 1}};
  book.indices = {0, 1, 2, 1, 0, 3, 0, 1, 4};
  const TriangleMesh b = simplifyQem(book, 0.34f);
  CHECK(b.triangleCount() == 3);
}

TEST_CASE("qem: uv seams stay closed (no cracks between split vertices)", "[qem]") {
  // Latitude-longitude sphere: the seam column and both poles are split per column (own uvs).
  const int nu = 48, nv = 24;
  TriangleMesh m;
  for (int j = 0; j <= nv; ++j)
    for (int i = 0; i <= nu; ++i) {
      const float phi = kPi * float(j) / float(nv), theta = 2 * kPi * float(i % nu) / float(nu);
      m.positions.emplace_back(std::sin(phi) * std::cos(theta), std::sin(phi) * std::sin(theta), std::cos(phi));
      if (j == 0) m.positions.back() = Vec3(0, 0, 1);
      if (j == nv) m.positions.back() = Vec3(0, 0, -1);
      m.uvs.emplace_back(float(i) / float(nu), float(j) / float(nv));
    }
  auto id = [&](int i, int j) { return std::uint32_t(j * (nu + 1) + i); };
  for (int j = 0; j < nv; ++j)
    for (int i = 0; i < nu; ++i) {
      if (j != 0) m.indices.insert(m.indices.end(), {id(i, j), id(i + 1, j + 1), id(i + 1, j)});
      if (j != nv - 1) m.indices.insert(m.indices.end(), {id(i, j), id(i, j + 1), id(i + 1, j + 1)});
    }
  // Outward orientation of the construction itself.
  for (std::size_t f = 0; f < m.triangleCount(); ++f) REQUIRE(glm::dot(test::faceNormal(m, f), m.positions[m.indices[3 * f]]) > 0.f);
  const TriangleMesh s = simplifyQem(m, 0.2f);
  CHECK(s.triangleCount() == std::size_t(std::llround(0.2 * double(m.triangleCount()))));
  const auto rep = weldByPosition(s.positions);
  std::vector<std::uint32_t> welded(s.indices.size());
  for (std::size_t i = 0; i < welded.size(); ++i) welded[i] = rep[s.indices[i]];
  CHECK(countOpenOrNonManifoldEdges(welded, s.positions.size()) == 0);  // watertight once welded
  CHECK(flippedFaces(s, m) == 0);
  const double h = test::hausdorff(s, m, 800);
  INFO("hausdorff " << h);
  CHECK(h < 0.05);
  // uvs stay on their side of the seam: no face spans u in [0, 0.25) and (0.75, 1].
  for (std::size_t f = 0; f < s.triangleCount(); ++f) {
    float lo = 1, hi = 0;
    for (int k = 0; k < 3; ++k) lo = std::min(lo, s.uvs[s.indices[3 * f + k]].x), hi = std::max(hi, s.uvs[s.indices[3 * f + k]].x);
    CHECK(hi - lo < 0.5f);
  }
}
