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
  // Empty, or one per position: the tangent (xyz, the direction of increasing u) and the bitangent sign
  // w = +-1 (glTF TANGENT: bitangent = cross(normal, tangent) * w). Without them, normal maps take a
  // per-triangle tangent from the uvs (shading/NormalMap.h).
  std::vector<Vec4> tangents;
  // Empty, or one per position: linear RGB vertex colours (glTF COLOR_0) multiplying the base colour.
  std::vector<Color> colors;
  std::vector<std::uint32_t> indices;  // 3 per triangle

  std::size_t triangleCount() const { return indices.size() / 3; }
  bool hasNormals() const { return !normals.empty(); }
  bool hasUvs() const { return !uvs.empty(); }
  bool hasTangents() const { return !tangents.empty() && tangents.size() == positions.size(); }
  bool hasColors() const { return !colors.empty() && colors.size() == positions.size(); }
};

}  // namespace lucent
