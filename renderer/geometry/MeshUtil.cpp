// Mesh adjacency (flat arrays, counting sorts) and mesh clean-up shared by the geometry modifiers.
#include <algorithm>
#include <bit>
#include <numeric>
#include <string>
#include <tuple>

#include "renderer/core/Error.h"
#include "renderer/geometry/Degenerate.h"
#include "renderer/geometry/MeshProcessing.h"
#include "renderer/geometry/MeshTopology.h"

namespace lucent {

EdgeTable buildEdgeTable(const std::vector<std::uint32_t>& indices, std::size_t vertexCount) {
  if (indices.size() % 3 != 0) throw Error("mesh: index count " + std::to_string(indices.size()) + " is not a multiple of 3");
  if (indices.size() >= std::size_t(0xffffffffu)) throw Error("mesh: too many triangles for 32-bit edge ids");
  for (std::uint32_t i : indices)
    if (i >= vertexCount)
      throw Error("mesh: index " + std::to_string(i) + " out of range (" + std::to_string(vertexCount) + " vertices)");

  const std::size_t corners = indices.size();
  // Bucket every corner's edge by its smaller endpoint (CSR), then sort each (small) bucket by the
  // larger endpoint: equal neighbours are the same undirected edge. O(F) plus tiny per-vertex sorts.
  std::vector<std::uint32_t> start(vertexCount + 1, 0);
  auto endpoints = [&](std::size_t c) {
    const std::size_t f = c / 3, k = c % 3;
    const std::uint32_t a = indices[c], b = indices[f * 3 + (k + 1) % 3];
    return std::pair{std::min(a, b), std::max(a, b)};
  };
  for (std::size_t c = 0; c < corners; ++c) ++start[endpoints(c).first + 1];
  for (std::size_t v = 0; v < vertexCount; ++v) start[v + 1] += start[v];
  std::vector<std::uint64_t> slots(corners);  // (hi << 32) | corner
  {
    std::vector<std::uint32_t> fill(start.begin(), start.end() - 1);
    for (std::size_t c = 0; c < corners; ++c) {
      const auto [lo, hi] = endpoints(c);
      slots[fill[lo]++] = (std::uint64_t(hi) << 32) | std::uint64_t(c);
    }
  }
  EdgeTable t;
  t.cornerEdge.resize(corners);
  t.edgeV0.reserve(corners / 2 + 16);
  t.edgeV1.reserve(corners / 2 + 16);
  t.faceCount.reserve(corners / 2 + 16);
  for (std::size_t v = 0; v < vertexCount; ++v) {
    auto* b = slots.data() + start[v];
    auto* e = slots.data() + start[v + 1];
    std::sort(b, e);
    std::uint32_t prevHi = 0xffffffffu;
    for (auto* s = b; s != e; ++s) {
      const std::uint32_t hi = std::uint32_t(*s >> 32), c = std::uint32_t(*s & 0xffffffffu);
      if (s == b || hi != prevHi) {
        t.edgeV0.push_back(std::uint32_t(v));
        t.edgeV1.push_back(hi);
        t.faceCount.push_back(0);
        prevHi = hi;
      }
      const auto id = std::uint32_t(t.edgeV0.size() - 1);
      t.cornerEdge[c] = id;
      ++t.faceCount[id];
    }
  }
  return t;
}

namespace {
// Bit pattern with -0 folded onto +0, so positions compare by value without NaN breaking the ordering.
std::uint32_t keyBits(float x) { return std::bit_cast<std::uint32_t>(x == 0.f ? 0.f : x); }
}  // namespace

std::vector<std::uint32_t> weldByPosition(const std::vector<Vec3>& positions) {
  const std::size_t n = positions.size();
  std::vector<std::uint32_t> order(n);
  std::iota(order.begin(), order.end(), 0u);
  auto key = [&](std::uint32_t i) {
    const Vec3& p = positions[i];
    return std::tuple{keyBits(p.x), keyBits(p.y), keyBits(p.z)};
  };
  std::sort(order.begin(), order.end(), [&](std::uint32_t a, std::uint32_t b) {
    const auto ka = key(a), kb = key(b);
    return ka != kb ? ka < kb : a < b;
  });
  std::vector<std::uint32_t> rep(n);
  for (std::size_t i = 0; i < n;) {
    std::size_t j = i;
    const auto k = key(order[i]);
    while (j < n && key(order[j]) == k) ++j;
    for (std::size_t m = i; m < j; ++m) rep[order[m]] = order[i];  // order[i] is the smallest index
    i = j;
  }
  return rep;
}

std::vector<Vec3> computeVertexNormals(const std::vector<Vec3>& positions, const std::vector<std::uint32_t>& indices,
                                       const std::vector<Vec3>* hints) {
  const std::size_t n = positions.size();
  // Double sums: a vertex of a 1M-triangle fan must not lose its small faces to rounding.
  std::vector<DVec3> acc(n, DVec3(0.0));
  std::vector<DVec3> largest(n, DVec3(0.0));
  std::vector<double> largestArea(n, 0.0);
  for (std::size_t f = 0; f + 2 < indices.size(); f += 3) {
    const std::uint32_t i0 = indices[f], i1 = indices[f + 1], i2 = indices[f + 2];
    const DVec3 p0(positions[i0]), p1(positions[i1]), p2(positions[i2]);
    const DVec3 c = glm::cross(p1 - p0, p2 - p0);  // |c| = 2 * area: area weighting for free
    const double a = glm::length(c);
    if (!(a > 0.0) || !std::isfinite(a)) continue;
    for (std::uint32_t v : {i0, i1, i2}) {
      acc[v] += c;
      if (a > largestArea[v]) largestArea[v] = a, largest[v] = c / a;
    }
  }
  // Share sums across vertices at the same position (seams), respecting authored hard edges.
  const std::vector<std::uint32_t> rep = weldByPosition(positions);
  std::vector<std::uint32_t> groupStart(n + 1, 0), members(n);
  for (std::size_t v = 0; v < n; ++v) ++groupStart[rep[v] + 1];
  for (std::size_t v = 0; v < n; ++v) groupStart[v + 1] += groupStart[v];
  {
    std::vector<std::uint32_t> fill(groupStart.begin(), groupStart.end() - 1);
    for (std::size_t v = 0; v < n; ++v) members[fill[rep[v]]++] = std::uint32_t(v);
  }
  const bool useHints = hints && hints->size() == n;
  constexpr float kCosHardEdge = 0.866f;  // 30 degrees
  std::vector<Vec3> out(n);
  for (std::size_t v = 0; v < n; ++v) {
    const std::uint32_t g = rep[v];
    DVec3 sum = acc[v];
    DVec3 big = largest[v];
    double bigArea = largestArea[v];
    for (std::uint32_t m = groupStart[g]; m < groupStart[g + 1]; ++m) {
      const std::uint32_t o = members[m];
      if (o == v) continue;
      if (useHints && glm::dot((*hints)[v], (*hints)[o]) < kCosHardEdge) continue;
      sum += acc[o];
      if (largestArea[o] > bigArea) bigArea = largestArea[o], big = largest[o];
    }
    const double len = glm::length(sum);
    if (len > 0.0 && std::isfinite(len))
      out[v] = Vec3(sum / len);
    else if (bigArea > 0.0)
      out[v] = Vec3(big);  // opposite faces cancelled (e.g. a sheet folded onto itself)
    else
      out[v] = Vec3(0.f, 0.f, 1.f);  // isolated vertex: any unit vector keeps shading finite
  }
  return out;
}

std::size_t countOpenOrNonManifoldEdges(const std::vector<std::uint32_t>& indices, std::size_t vertexCount) {
  const EdgeTable t = buildEdgeTable(indices, vertexCount);
  return std::size_t(std::count_if(t.faceCount.begin(), t.faceCount.end(), [](std::uint32_t c) { return c != 2; }));
}

std::size_t dropDegenerateTriangles(TriangleMesh& mesh) {
  if (mesh.indices.size() % 3 != 0)
    throw Error("mesh: index count " + std::to_string(mesh.indices.size()) + " is not a multiple of 3");
  const std::size_t n = mesh.positions.size();
  // A vertex is unusable if it is not finite or beyond the coordinate limit (geometry/Degenerate.h).
  std::vector<std::uint8_t> bad(n);
  for (std::size_t v = 0; v < n; ++v) bad[v] = !isUsableVertex(mesh.positions[v]);
  // Zero area relative to the edge lengths: |e1 x e2| <= eps * longest^2 (height/base ratio below
  // ~1e-7, i.e. collinear up to float rounding of the input). Computed in double so the test itself
  // does not round a thin but valid triangle to zero.
  constexpr double kRelArea = 1e-7;
  std::size_t out = 0, dropped = 0;
  for (std::size_t f = 0; f < mesh.indices.size(); f += 3) {
    const std::uint32_t i0 = mesh.indices[f], i1 = mesh.indices[f + 1], i2 = mesh.indices[f + 2];
    if (i0 >= n || i1 >= n || i2 >= n)
      throw Error("mesh: index out of range in triangle " + std::to_string(f / 3) + " (" + std::to_string(n) + " vertices)");
    bool degenerate = i0 == i1 || i1 == i2 || i0 == i2 || bad[i0] || bad[i1] || bad[i2];
    if (!degenerate) {
      const DVec3 p0(mesh.positions[i0]), p1(mesh.positions[i1]), p2(mesh.positions[i2]);
      const DVec3 e0 = p1 - p0, e1 = p2 - p0, e2 = p2 - p1;
      const double longest2 = std::max({glm::dot(e0, e0), glm::dot(e1, e1), glm::dot(e2, e2)});
      const double cross = glm::length(glm::cross(e0, e1));
      degenerate = !(cross > kRelArea * longest2);
    }
    if (degenerate) {
      ++dropped;
      continue;
    }
    mesh.indices[out++] = i0;
    mesh.indices[out++] = i1;
    mesh.indices[out++] = i2;
  }
  mesh.indices.resize(out);
  return dropped;
}

}  // namespace lucent
