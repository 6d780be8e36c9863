#include <catch2/catch.hpp>

#include <random>

#include "TestMeshes.h"
#include "renderer/core/Error.h"
#include "renderer/geometry/MeshProcessing.h"

using namespace lucent;

namespace {
bool indicesValid(const TriangleMesh& m) {
  if (m.indices.size() % 3 != 0) return false;
  for (std::uint32_t i : m.indices)
    if (i >= m.positions.size()) return false;
  return (m.uvs.empty() || m.uvs.size() == m.positions.size()) && (m.normals.empty() || m.normals.size() == m.positions.size());
}
}  // namespace

TEST_CASE("garbage meshes: subdivision, simplification and clean-up never crash", "[garbage]") {
  // Random soups over few vertices: repeated indices, duplicate faces, non-manifold fans, coincident
  // and collinear points, isolated vertices (TESTS.md garbage_mesh_commit, adapted to the modifiers).
  for (std::uint32_t seed = 0; seed < 300; ++seed) {
    std::mt19937 rng(seed);
    const int nv = 3 + int(rng() % 20), nf = 1 + int(rng() % 60);
    TriangleMesh m;
    std::uniform_int_distribution<int> grid(-2, 2);  // few distinct coordinates: many coincident points
    for (int i = 0; i < nv; ++i) m.positions.emplace_back(float(grid(rng)), float(grid(rng)), float(grid(rng)) * 0.5f);
    if (seed % 2) m.uvs.assign(std::size_t(nv), Vec2(0.5f));
    if (seed % 3 == 0) m.normals.assign(std::size_t(nv), Vec3(0, 0, 1));
    for (int f = 0; f < 3 * nf; ++f) m.indices.push_back(std::uint32_t(rng() % std::uint32_t(nv)));
    INFO("seed " << seed);

    const TriangleMesh s = loopSubdivide(m, 2);
    REQUIRE(indicesValid(s));
    REQUIRE(s.triangleCount() == 16 * m.triangleCount());
    for (const Vec3& p : s.positions) REQUIRE(isFinite(p));
    for (const Vec3& n : s.normals) REQUIRE(isFinite(n));

    for (float keep : {0.7f, 0.2f, 0.01f}) {
      const TriangleMesh q = simplifyQem(m, keep);
      REQUIRE(indicesValid(q));
      REQUIRE(q.triangleCount() <= m.triangleCount());
      for (const Vec3& p : q.positions) REQUIRE(isFinite(p));
    }
    TriangleMesh c = m;
    const std::size_t dropped = dropDegenerateTriangles(c);
    REQUIRE(c.triangleCount() + dropped == m.triangleCount());
    const TriangleMesh qc = simplifyQem(c.indices.empty() ? m : c, 0.5f);
    REQUIRE(indicesValid(qc));
  }
}
