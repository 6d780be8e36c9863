#pragma once
// Indexed triangle mesh, structure of arrays, in world space once a scene is loaded.
#include <cstdint>
#include <vector>

#include "renderer/core/Math.h"

namespace lucent {

struct TriangleMesh {
  std::vector<Vec3> positions;
  std::vector<Vec3> normals;  // empty, or one per position
  std::vector<Vec2> uvs;      // empty, or one per position
  std::vector<std::uint32_t> indices;  // 3 per triangle

  std::size_t triangleCount() const { return indices.size() / 3; }
  bool hasNormals() const { return !normals.empty(); }
  bool hasUvs() const { return !uvs.empty(); }
};

}  // namespace lucent
