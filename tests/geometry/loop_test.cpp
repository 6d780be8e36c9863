#include <catch2/catch.hpp>

#include <set>

#include "TestMeshes.h"
#include "renderer/core/Error.h"
#include "renderer/geometry/MeshProcessing.h"

using namespace lucent;

TEST_CASE("loop: V' = V + E and F' = 4F per level", "[loop]") {
  for (const TriangleMesh& base : {test::tetrahedron(), test::icosahedron(), test::cube(), test::grid(3)}) {
    TriangleMesh m = base;
    for (int level = 1; level <= 4; ++level) {
      const std::size_t V = m.positions.size(), F = m.triangleCount();
      const std::size_t E = buildEdgeTable(m.indices, V).edgeCount();
      TriangleMesh next = loopSubdivide(m, 1);
      CHECK(next.positions.size() == V + E);
      CHECK(next.triangleCount() == 4 * F);
      m = std::move(next);
    }
    // N levels at once equal N single levels.
    const TriangleMesh all = loopSubdivide(base, 4);
    CHECK(all.positions == m.positions);
    CHECK(all.indices == m.indices);
  }
  // Closed-form counts for the tetrahedron: V = 4, 10, 34, 130; F = 4 * 4^N.
  CHECK(loopSubdivide(test::tetrahedron(), 3).positions.size() == 130);
  CHECK(loopSubdivide(test::icosahedron(), 2).positions.size() == 162);
  CHECK(loopSubdivide(test::cube(), 2).positions.size() == 98);
}

TEST_CASE("loop: tetrahedron level 1 matches the hand-computed rules", "[loop]") {
  // Regular tetrahedron centred at the origin: sum of a vertex's neighbours = -v, so the vertex rule
  // with n = 3, beta = 3/16 gives (1 - 9/16) v - 3/16 v = v / 4; the edge rule 3/8 (a+b) + 1/8 (c+d)
  // with c + d = -(a + b) gives (a + b) / 4.
  const TriangleMesh t = test::tetrahedron();
  const TriangleMesh s = loopSubdivide(t, 1);
  for (int v = 0; v < 4; ++v) CHECK(glm::length(s.positions[std::size_t(v)] - t.positions[std::size_t(v)] / 4.f) < 1e-6f);
  const EdgeTable e = buildEdgeTable(t.indices, 4);
  for (std::size_t i = 0; i < e.edgeCount(); ++i) {
    const Vec3 expect = (t.positions[e.edgeV0[i]] + t.positions[e.edgeV1[i]]) / 4.f;
    CHECK(glm::length(s.positions[4 + i] - expect) < 1e-6f);
  }
  // Icosahedron (valence 5, Warren's beta = 3/40): v' = (1 - 5 beta) v + beta * sum(neighbours).
  const TriangleMesh ico = test::icosahedron();
  const TriangleMesh si = loopSubdivide(ico, 1);
  const EdgeTable ei = buildEdgeTable(ico.indices, 12);
  std::vector<Vec3> sum(12, Vec3(0));
  for (std::size_t i = 0; i < ei.edgeCount(); ++i)
    sum[ei.edgeV0[i]] += ico.positions[ei.edgeV1[i]], sum[ei.edgeV1[i]] += ico.positions[ei.edgeV0[i]];
  const float beta = 3.f / 40.f;
  for (std::size_t v = 0; v < 12; ++v)
    CHECK(glm::length(si.positions[v] - ((1 - 5 * beta) * ico.positions[v] + beta * sum[v])) < 1e-6f);
}

TEST_CASE("loop: converges toward a smooth surface and closed meshes stay closed", "[loop]") {
  for (const TriangleMesh& base : {test::tetrahedron(), test::icosahedron(), test::cube()}) {
    TriangleMesh m = base;
    double prev = test::maxNeighbourNormalAngle(m);
    const double initial = prev;
    for (int level = 1; level <= 5; ++level) {
      m = loopSubdivide(m, 1);
      const double dev = test::maxNeighbourNormalAngle(m);
      CHECK(dev < prev);
      prev = dev;
      CHECK(countOpenOrNonManifoldEdges(m.indices, m.positions.size()) == 0);
      // Outward orientation is kept: every face normal points away from the centre (convex input).
      for (std::size_t f = 0; f < m.triangleCount(); ++f) {
        const Vec3 c = m.positions[m.indices[3 * f]] + m.positions[m.indices[3 * f + 1]] + m.positions[m.indices[3 * f + 2]];
        REQUIRE(glm::dot(test::faceNormal(m, f), c) > 0.f);
      }
    }
    // Five levels: the deviation shrinks geometrically (about x0.5 per level at regular vertices,
    // x0.66 around the cube's irregular ones).
    CHECK(prev < 0.2 * initial);
  }
}

TEST_CASE("loop: open grid boundary follows the boundary curve rules only", "[loop]") {
  TriangleMesh m = test::grid(4);
  // Interior bumps must not pull the boundary: Hoppe's crease rules use boundary neighbours only.
  for (std::size_t v = 0; v < m.positions.size(); ++v) {
    const Vec3 p = m.positions[v];
    if (p.x > 0 && p.x < 1 && p.y > 0 && p.y < 1) m.positions[v].z = 0.3f * std::sin(7.f * p.x + 3.f * p.y);
  }
  for (int level = 1; level <= 3; ++level) {
    const EdgeTable e = buildEdgeTable(m.indices, m.positions.size());
    // Reference: cubic B-spline refinement of the boundary polygon (1/8-3/4-1/8 and midpoints).
    std::vector<Vec3> nbr(m.positions.size(), Vec3(0));
    std::vector<int> count(m.positions.size(), 0);
    std::vector<Vec3> expected;
    for (std::size_t i = 0; i < e.edgeCount(); ++i) {
      if (e.faceCount[i] != 1) continue;
      const auto a = e.edgeV0[i], b = e.edgeV1[i];
      nbr[a] += m.positions[b], nbr[b] += m.positions[a];
      ++count[a], ++count[b];
      expected.push_back(0.5f * (m.positions[a] + m.positions[b]));
    }
    for (std::size_t v = 0; v < m.positions.size(); ++v)
      if (count[v] == 2) expected.push_back(0.75f * m.positions[v] + 0.125f * nbr[v]);
    m = loopSubdivide(m, 1);
    const EdgeTable e2 = buildEdgeTable(m.indices, m.positions.size());
    std::set<std::uint32_t> boundary;
    for (std::size_t i = 0; i < e2.edgeCount(); ++i)
      if (e2.faceCount[i] == 1) boundary.insert(e2.edgeV0[i]), boundary.insert(e2.edgeV1[i]);
    REQUIRE(boundary.size() == expected.size());
    for (std::uint32_t v : boundary) {
      const Vec3 p = m.positions[v];
      CHECK(p.z == 0.f);  // stays in the boundary's plane despite the interior bumps
      double best = 1e9;
      for (const Vec3& q : expected) best = std::min(best, double(glm::length(p - q)));
      CHECK(best < 1e-6);
    }
  }
}

TEST_CASE("loop: uvs carried along and normals recomputed", "[loop]") {
  const TriangleMesh g = test::grid(3);
  const TriangleMesh s = loopSubdivide(g, 1);
  REQUIRE(s.uvs.size() == s.positions.size());
  CHECK(s.normals.empty());  // input had none
  const EdgeTable e = buildEdgeTable(g.indices, g.positions.size());
  for (std::size_t v = 0; v < g.positions.size(); ++v) CHECK(s.uvs[v] == g.uvs[v]);
  for (std::size_t i = 0; i < e.edgeCount(); ++i)
    CHECK(glm::length(s.uvs[g.positions.size() + i] - 0.5f * (g.uvs[e.edgeV0[i]] + g.uvs[e.edgeV1[i]])) < 1e-7f);

  TriangleMesh sphere = test::icosphere(1);
  sphere.normals.assign(sphere.positions.size(), Vec3(0, 0, 1));  // deliberately wrong: must be recomputed
  const TriangleMesh ss = loopSubdivide(sphere, 2);
  REQUIRE(ss.normals.size() == ss.positions.size());
  for (std::size_t v = 0; v < ss.positions.size(); ++v) {
    CHECK(glm::length(ss.normals[v]) == Approx(1.f).epsilon(1e-5));
    CHECK(glm::dot(ss.normals[v], glm::normalize(ss.positions[v])) > 0.99f);  // smooth sphere-like normals
  }
}

TEST_CASE("loop: uv seams (split vertices) do not open cracks", "[loop]") {
  // The cube with 24 vertices (4 per face, own uvs) subdivides like the 8-vertex cube.
  const TriangleMesh c8 = test::cube();
  TriangleMesh c24;
  for (std::size_t f = 0; f < 6; ++f) {
    const std::uint32_t base = std::uint32_t(c24.positions.size());
    const std::uint32_t q[4] = {c8.indices[6 * f], c8.indices[6 * f + 1], c8.indices[6 * f + 2], c8.indices[6 * f + 5]};
    for (int k = 0; k < 4; ++k) {
      c24.positions.push_back(c8.positions[q[k]]);
      c24.uvs.emplace_back(k == 1 || k == 2 ? 1.f : 0.f, k >= 2 ? 1.f : 0.f);
    }
    for (std::uint32_t k : {0u, 1u, 2u, 0u, 2u, 3u}) c24.indices.push_back(base + k);
  }
  const TriangleMesh a = loopSubdivide(c8, 3), b = loopSubdivide(c24, 3);
  REQUIRE(b.triangleCount() == a.triangleCount());
  // Same surface: every vertex of b is a vertex of a (bitwise), and b welded by position is closed.
  std::set<std::tuple<float, float, float>> pa;
  for (const Vec3& p : a.positions) pa.insert({p.x, p.y, p.z});
  for (const Vec3& p : b.positions) REQUIRE(pa.count({p.x, p.y, p.z}) == 1);
  const auto rep = weldByPosition(b.positions);
  std::vector<std::uint32_t> welded(b.indices.size());
  for (std::size_t i = 0; i < welded.size(); ++i) welded[i] = rep[b.indices[i]];
  CHECK(countOpenOrNonManifoldEdges(welded, b.positions.size()) == 0);
  for (const Vec2& uv : b.uvs) CHECK((uv.x >= 0 && uv.x <= 1 && uv.y >= 0 && uv.y <= 1));
}

TEST_CASE("loop: non-manifold edges and bad input do not crash", "[loop]") {
  // Three triangles on one edge (a "book"), plus a triangle with a repeated index.
  TriangleMesh m;
  m.positions = {{0, 0, 0}, {1, 0, 0}, {0.5f, 1, 0}, {0.5f, -1, 0}, {0.5f, 0, 1}, {2, 2, 2}};
  m.indices = {0, 1, 2, 1, 0, 3, 0, 1, 4, 5, 5, 2};
  const TriangleMesh s = loopSubdivide(m, 2);
  CHECK(s.triangleCount() == 4 * 4 * 4);
  for (const Vec3& p : s.positions) CHECK(isFinite(p));
  // The non-manifold edge is a crease: its points stay on the segment (0,0,0)-(1,0,0).
  const TriangleMesh s1 = loopSubdivide(m, 1);
  const EdgeTable e = buildEdgeTable(m.indices, m.positions.size());
  for (std::size_t i = 0; i < e.edgeCount(); ++i)
    if (e.faceCount[i] == 3) CHECK(s1.positions[m.positions.size() + i] == Vec3(0.5f, 0, 0));

  CHECK(loopSubdivide(m, 0).positions == m.positions);
  CHECK_THROWS_AS(loopSubdivide(m, -1), Error);
  CHECK_THROWS_AS(loopSubdivide(m, 7), Error);
  TriangleMesh bad = m;
  bad.indices.push_back(0);
  CHECK_THROWS_AS(loopSubdivide(bad, 1), Error);
  bad = m;
  bad.indices[0] = 99;
  CHECK_THROWS_AS(loopSubdivide(bad, 1), Error);
  bad = m;
  bad.uvs.resize(2);
  CHECK_THROWS_AS(loopSubdivide(bad, 1), Error);
}
