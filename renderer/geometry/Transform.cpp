#include "renderer/geometry/Transform.h"

#include <cmath>
#include <utility>

#include <glm/gtc/matrix_transform.hpp>

namespace lucent {

DMat4 translation(const DVec3& t) { return glm::translate(DMat4(1.0), t); }

DMat4 scaling(const DVec3& s) { return glm::scale(DMat4(1.0), s); }

DMat4 rotation(const DVec3& axis, double degrees) {
  return glm::rotate(DMat4(1.0), glm::radians(degrees), glm::normalize(axis));
}

DMat4 fromRowMajor(const std::array<double, 16>& rows) {
  DMat4 m(1.0);
  for (int r = 0; r < 4; ++r)
    for (int c = 0; c < 4; ++c) m[c][r] = rows[static_cast<std::size_t>(r * 4 + c)];  // glm: m[column][row]
  return m;
}

bool isAffine(const DMat4& m, double tolerance) {
  return std::abs(m[0][3]) <= tolerance && std::abs(m[1][3]) <= tolerance && std::abs(m[2][3]) <= tolerance &&
         std::abs(m[3][3] - 1.0) <= tolerance;
}

double linearDeterminant(const DMat4& m) { return glm::determinant(glm::dmat3(m)); }

std::optional<double> uniformScaleFactor(const DMat4& m, double relTolerance) {
  const glm::dmat3 l(m);
  // For a similarity L = s*Q with Q orthogonal, L^T L = s^2 I.
  const glm::dmat3 g = glm::transpose(l) * l;
  const double s2 = (g[0][0] + g[1][1] + g[2][2]) / 3.0;
  if (!(s2 > 0.0) || !std::isfinite(s2)) return std::nullopt;
  for (int c = 0; c < 3; ++c)
    for (int r = 0; r < 3; ++r) {
      const double expected = (r == c) ? s2 : 0.0;
      if (std::abs(g[c][r] - expected) > relTolerance * s2) return std::nullopt;
    }
  return std::sqrt(s2);
}

Vec3 transformPoint(const DMat4& m, const Vec3& p) {
  const glm::dvec4 q = m * glm::dvec4(DVec3(p), 1.0);
  return Vec3(DVec3(q));
}

Vec3 transformVector(const DMat4& m, const Vec3& v) { return Vec3(glm::dmat3(m) * DVec3(v)); }

glm::dmat3 normalMatrix(const DMat4& m) { return glm::transpose(glm::inverse(glm::dmat3(m))); }

Vec3 transformNormal(const glm::dmat3& inverseTranspose, const Vec3& n) {
  // A zero normal (accepted input meaning "no direction", docs/scene-format.md) stays zero, not 0/0.
  if (n == Vec3(0.f)) return n;
  return Vec3(glm::normalize(inverseTranspose * DVec3(n)));
}

void transformMesh(TriangleMesh& mesh, const DMat4& m) {
  for (auto& p : mesh.positions) p = transformPoint(m, p);
  if (mesh.hasNormals()) {
    const glm::dmat3 nm = normalMatrix(m);
    for (auto& n : mesh.normals) n = transformNormal(nm, n);
  }
  // Tangents are directions on the surface: the linear part itself (not the inverse transpose); a
  // mirror flips the bitangent cross(n, t), so the sign w flips with it.
  const bool mirror = linearDeterminant(m) < 0.0;
  if (!mesh.tangents.empty()) {
    const glm::dmat3 lin(m);
    for (auto& t : mesh.tangents) {
      const Vec3 v(lin * glm::dvec3(Vec3(t)));
      t = Vec4(isFinite(v) ? v : Vec3(0.f), mirror ? -t.w : t.w);
    }
  }
  if (mirror)
    for (std::size_t t = 0; t + 2 < mesh.indices.size(); t += 3) std::swap(mesh.indices[t + 1], mesh.indices[t + 2]);
}

}  // namespace lucent
