#include "renderer/geometry/Degenerate.h"

#include <cmath>

#include "renderer/core/Limits.h"

namespace lucent {

bool isUsableVertex(const Vec3& p) {
  return isFinite(p) && maxComponent(glm::abs(p)) <= static_cast<float>(limits::kMaxCoordinate);
}

std::optional<Vec3> triangleNormal(const Vec3& p0, const Vec3& p1, const Vec3& p2) {
  if (!isUsableVertex(p0) || !isUsableVertex(p1) || !isUsableVertex(p2)) return std::nullopt;
  const DVec3 cr = glm::cross(DVec3(p1) - DVec3(p0), DVec3(p2) - DVec3(p0));
  const double len = glm::length(cr);
  if (!(len > 0.0) || !std::isfinite(len)) return std::nullopt;
  // The float normal can still fail (a length that is a denormal in double): then it is no direction.
  const Vec3 n(cr / len);
  if (!isFinite(n) || glm::length(n) < 0.5f) return std::nullopt;
  return n;
}

std::optional<Vec3> triangleNormal(const TriangleMesh& mesh, std::size_t t) {
  const std::size_t nv = mesh.positions.size();
  const std::uint32_t a = mesh.indices[3 * t], b = mesh.indices[3 * t + 1], c = mesh.indices[3 * t + 2];
  if (a >= nv || b >= nv || c >= nv || a == b || b == c || a == c) return std::nullopt;
  return triangleNormal(mesh.positions[a], mesh.positions[b], mesh.positions[c]);
}

bool isDegenerateSphere(const Vec3& center, float radius) {
  return !isUsableVertex(center) || !(radius > 0.f) || !std::isfinite(radius);
}

Vec3 unitOrZero(const Vec3& n) {
  const float len = glm::length(n);
  if (!(len > 0.f)) return Vec3(0.f);
  if (std::isfinite(len)) return n / len;
  return Vec3(glm::normalize(DVec3(n)));
}

}  // namespace lucent
