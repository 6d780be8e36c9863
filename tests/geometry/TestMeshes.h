#pragma once
// Procedural meshes and measurements shared by the geometry tests.
#include <array>
#include <cmath>
#include <cstdint>
#include <map>
#include <random>
#include <utility>
#include <vector>

#include "renderer/geometry/MeshTopology.h"
#include "renderer/geometry/TriangleMesh.h"

namespace lucent::test {

inline TriangleMesh tetrahedron() {
  TriangleMesh m;
  m.positions = {{1, 1, 1}, {1, -1, -1}, {-1, 1, -1}, {-1, -1, 1}};
  m.indices = {0, 1, 2, 0, 3, 1, 0, 2, 3, 1, 3, 2};  // outward
  return m;
}

inline TriangleMesh cube() {
  TriangleMesh m;
  for (int i = 0; i < 8; ++i) m.positions.emplace_back(i & 1 ? 1.f : -1.f, i & 2 ? 1.f : -1.f, i & 4 ? 1.f : -1.f);
  // Quads (outward, counter-clockwise) split into two triangles each.
  const int q[6][4] = {{0, 2, 3, 1}, {4, 5, 7, 6}, {0, 1, 5, 4}, {2, 6, 7, 3}, {0, 4, 6, 2}, {1, 3, 7, 5}};
  for (auto& f : q)
    for (int k : {f[0], f[1], f[2], f[0], f[2], f[3]}) m.indices.push_back(std::uint32_t(k));
  return m;
}

inline TriangleMesh icosahedron() {
  const float t = (1.f + std::sqrt(5.f)) / 2.f;
  TriangleMesh m;
  m.positions = {{-1, t, 0}, {1, t, 0}, {-1, -t, 0}, {1, -t, 0}, {0, -1, t}, {0, 1, t},
                 {0, -1, -t}, {0, 1, -t}, {t, 0, -1}, {t, 0, 1}, {-t, 0, -1}, {-t, 0, 1}};
  for (auto& p : m.positions) p = glm::normalize(p);
  m.indices = {0, 11, 5, 0, 5, 1, 0, 1, 7, 0, 7, 10, 0, 10, 11, 1, 5, 9, 5, 11, 4, 11, 10, 2, 10, 7, 6, 7, 1, 8,
               3, 9, 4, 3, 4, 2, 3, 2, 6, 3, 6, 8, 3, 8, 9, 4, 9, 5, 2, 4, 11, 6, 2, 10, 8, 6, 7, 9, 8, 1};
  return m;
}

// Icosphere by midpoint splitting projected to the unit sphere (independent of the code under test).
inline TriangleMesh icosphere(int levels) {
  TriangleMesh m = icosahedron();
  for (int l = 0; l < levels; ++l) {
    std::map<std::pair<std::uint32_t, std::uint32_t>, std::uint32_t> mid;
    auto midpoint = [&](std::uint32_t a, std::uint32_t b) {
      const auto key = std::minmax(a, b);
      auto it = mid.find(key);
      if (it != mid.end()) return it->second;
      const auto id = std::uint32_t(m.positions.size());
      m.positions.push_back(glm::normalize(m.positions[a] + m.positions[b]));
      mid.emplace(key, id);
      return id;
    };
    std::vector<std::uint32_t> out;
    for (std::size_t f = 0; f < m.indices.size(); f += 3) {
      const std::uint32_t a = m.indices[f], b = m.indices[f + 1], c = m.indices[f + 2];
      const std::uint32_t ab = midpoint(a, b), bc = midpoint(b, c), ca = midpoint(c, a);
      for (std::uint32_t k : {a, ab, ca, b, bc, ab, c, ca, bc, ab, bc, ca}) out.push_back(k);
    }
    m.indices = std::move(out);
  }
  return m;
}

// A "bunny-like" closed test blob: a star-shaped surface with lobes (an ear-like bump, a tail-like
// bump), low-frequency waves and seeded per-vertex noise. Closed, genus 0, irregular curvature.
inline TriangleMesh noisyBlob(int levels, std::uint32_t seed = 7) {
  TriangleMesh m = icosphere(levels);
  std::mt19937 rng(seed);
  std::uniform_real_distribution<float> noise(-0.01f, 0.01f);
  auto lobe = [](const Vec3& d, const Vec3& axis, float h, float k) { return h * std::exp(k * (glm::dot(d, axis) - 1.f)); };
  for (auto& p : m.positions) {
    const Vec3 d = glm::normalize(p);
    float r = 1.f + 0.12f * std::sin(3.f * d.x) * std::cos(2.f * d.y) + 0.08f * std::sin(5.f * d.z + 1.f);
    r += lobe(d, glm::normalize(Vec3(0.3f, 1.f, 0.2f)), 0.45f, 12.f);   // "ear"
    r += lobe(d, glm::normalize(Vec3(-0.2f, 0.9f, -0.3f)), 0.35f, 14.f);  // second "ear"
    r += lobe(d, Vec3(0.f, 0.f, -1.f), 0.15f, 8.f);                      // "tail"
    r += noise(rng);
    p = d * r * Vec3(1.2f, 1.f, 0.9f);
  }
  return m;
}

// Regular n x n quad grid on [0,1]^2 (z = 0), triangulated, with uvs = (x, y).
inline TriangleMesh grid(int n) {
  TriangleMesh m;
  for (int j = 0; j <= n; ++j)
    for (int i = 0; i <= n; ++i) {
      m.positions.emplace_back(float(i) / float(n), float(j) / float(n), 0.f);
      m.uvs.emplace_back(float(i) / float(n), float(j) / float(n));
    }
  auto id = [n](int i, int j) { return std::uint32_t(j * (n + 1) + i); };
  for (int j = 0; j < n; ++j)
    for (int i = 0; i < n; ++i) {
      const bool flip = (i + j) % 2 == 1;  // alternate diagonals: valences 4, 6 and 8 inside
      if (!flip) {
        for (auto k : {id(i, j), id(i + 1, j), id(i + 1, j + 1), id(i, j), id(i + 1, j + 1), id(i, j + 1)}) m.indices.push_back(k);
      } else {
        for (auto k : {id(i, j), id(i + 1, j), id(i, j + 1), id(i + 1, j), id(i + 1, j + 1), id(i, j + 1)}) m.indices.push_back(k);
      }
    }
  return m;
}

inline Vec3 faceNormal(const TriangleMesh& m, std::size_t f) {
  const Vec3 &a = m.positions[m.indices[3 * f]], &b = m.positions[m.indices[3 * f + 1]], &c = m.positions[m.indices[3 * f + 2]];
  return glm::cross(b - a, c - a);
}

// Largest angle (radians) between the normals of two faces sharing an edge.
inline double maxNeighbourNormalAngle(const TriangleMesh& m) {
  const EdgeTable t = buildEdgeTable(m.indices, m.positions.size());
  std::vector<std::int64_t> firstFace(t.edgeCount(), -1);
  double worst = 0.0;
  for (std::size_t c = 0; c < m.indices.size(); ++c) {
    const std::uint32_t e = t.cornerEdge[c];
    const std::size_t f = c / 3;
    if (firstFace[e] < 0) {
      firstFace[e] = std::int64_t(f);
      continue;
    }
    const DVec3 n0 = glm::normalize(DVec3(faceNormal(m, std::size_t(firstFace[e])))), n1 = glm::normalize(DVec3(faceNormal(m, f)));
    worst = std::max(worst, std::acos(std::clamp(glm::dot(n0, n1), -1.0, 1.0)));
  }
  return worst;
}

// Closest point on triangle abc to p (Ericson, Real-Time Collision Detection 5.1.5).
inline DVec3 closestOnTriangle(const DVec3& p, const DVec3& a, const DVec3& b, const DVec3& c) {
  const DVec3 ab = b - a, ac = c - a, ap = p - a;
  const double d1 = glm::dot(ab, ap), d2 = glm::dot(ac, ap);
  if (d1 <= 0 && d2 <= 0) return a;
  const DVec3 bp = p - b;
  const double d3 = glm::dot(ab, bp), d4 = glm::dot(ac, bp);
  if (d3 >= 0 && d4 <= d3) return b;
  const double vc = d1 * d4 - d3 * d2;
  if (vc <= 0 && d1 >= 0 && d3 <= 0) return a + ab * (d1 / (d1 - d3));
  const DVec3 cp = p - c;
  const double d5 = glm::dot(ab, cp), d6 = glm::dot(ac, cp);
  if (d6 >= 0 && d5 <= d6) return c;
  const double vb = d5 * d2 - d1 * d6;
  if (vb <= 0 && d2 >= 0 && d6 <= 0) return a + ac * (d2 / (d2 - d6));
  const double va = d3 * d6 - d5 * d4;
  if (va <= 0 && (d4 - d3) >= 0 && (d5 - d6) >= 0) return b + (c - b) * ((d4 - d3) / ((d4 - d3) + (d5 - d6)));
  const double denom = 1.0 / (va + vb + vc);
  return a + ab * (vb * denom) + ac * (vc * denom);
}

// Distance from p to mesh m (brute force) and the index of the closest face.
inline double distanceToMesh(const DVec3& p, const TriangleMesh& m, std::size_t* face = nullptr) {
  double best = 1e300;
  for (std::size_t f = 0; f < m.triangleCount(); ++f) {
    const DVec3 q = closestOnTriangle(p, DVec3(m.positions[m.indices[3 * f]]), DVec3(m.positions[m.indices[3 * f + 1]]),
                                      DVec3(m.positions[m.indices[3 * f + 2]]));
    const double d = glm::length(p - q);
    if (d < best) {
      best = d;
      if (face) *face = f;
    }
  }
  return best;
}

// Points on m: every vertex plus `count` area-uniform random surface samples.
inline std::vector<DVec3> surfaceSamples(const TriangleMesh& m, int count, std::uint32_t seed) {
  std::vector<DVec3> out(m.positions.begin(), m.positions.end());
  std::vector<double> cdf;
  double total = 0;
  for (std::size_t f = 0; f < m.triangleCount(); ++f) cdf.push_back(total += glm::length(DVec3(faceNormal(m, f))));
  std::mt19937 rng(seed);
  std::uniform_real_distribution<double> u(0.0, 1.0);
  for (int i = 0; i < count; ++i) {
    const std::size_t f = std::size_t(std::lower_bound(cdf.begin(), cdf.end(), u(rng) * total) - cdf.begin());
    double s = u(rng), t = u(rng);
    if (s + t > 1) s = 1 - s, t = 1 - t;
    const DVec3 a(m.positions[m.indices[3 * f]]), b(m.positions[m.indices[3 * f + 1]]), c(m.positions[m.indices[3 * f + 2]]);
    out.push_back(a + s * (b - a) + t * (c - a));
  }
  return out;
}

// Symmetric sampled Hausdorff distance.
inline double hausdorff(const TriangleMesh& a, const TriangleMesh& b, int samples = 1500) {
  double h = 0;
  for (const DVec3& p : surfaceSamples(a, samples, 1)) h = std::max(h, distanceToMesh(p, b));
  for (const DVec3& p : surfaceSamples(b, samples, 2)) h = std::max(h, distanceToMesh(p, a));
  return h;
}

inline double surfaceArea(const TriangleMesh& m) {
  double a = 0;
  for (std::size_t f = 0; f < m.triangleCount(); ++f) a += 0.5 * glm::length(DVec3(faceNormal(m, f)));
  return a;
}

}  // namespace lucent::test
