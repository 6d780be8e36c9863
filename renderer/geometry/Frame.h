#pragma once
// Orthonormal basis around a unit normal (Duff et al. 2017, "Building an Orthonormal Basis, Revisited"):
// branchless, exact on the axes, no degeneracy near +-z.
#include "renderer/core/Math.h"

namespace lucent {

struct Frame {
  Vec3 s, t, n;

  static Frame fromNormal(const Vec3& n) {
    const float sign = std::copysign(1.0f, n.z);
    const float a = -1.0f / (sign + n.z);
    const float b = n.x * n.y * a;
    return {Vec3(1.0f + sign * n.x * n.x * a, sign * b, -sign * n.x), Vec3(b, sign + n.y * n.y * a, -n.y), n};
  }
  Vec3 toLocal(const Vec3& v) const { return {glm::dot(v, s), glm::dot(v, t), glm::dot(v, n)}; }
  Vec3 toWorld(const Vec3& v) const { return s * v.x + t * v.y + n * v.z; }
};

}  // namespace lucent
