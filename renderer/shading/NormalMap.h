#pragma once
// Tangent-space normal mapping, shared by the ray tracers and the rasterizer so the modes agree.
//
// The tangent frame at a point: t from the mesh's TANGENT attribute (interpolated, with its w sign), or,
// when the file has none, per triangle from its uvs: t = dp/du, the bitangent sign chosen so that
// b = cross(n, t) * sign points along -dp/dv (up in the image: uv (0, 0) is the image's top-left, and a
// normal map's +y is up in the image, the glTF and OpenGL convention). This is the glTF sample viewer's
// derivative method made orientation-aware; it is not MikkTSpace (the spec's SHOULD), so a normal map
// baked against MikkTSpace tangents on a curved, seamed mesh can differ at the seams: files that care
// ship TANGENT, which is read as is.
//
// Guards (docs/scene-format.md, "Normal maps"): a triangle whose uvs do not span a plane (degenerate
// uvs) has no tangent and keeps its interpolated normal; a texel that decodes to a zero or non-finite
// vector keeps it too; and a mapped normal that falls below (or too close to) the geometric surface is
// bent back to 0.02 above it, so a light above the surface never gets cos <= 0 from the shading normal
// alone (black pixels) and nothing is ever NaN.
#include <cmath>

#include "renderer/core/Math.h"

namespace lucent {

// The smallest cosine between a mapped normal and the geometric normal (about 88.9 degrees).
inline constexpr float kMinNormalMapCos = 0.02f;

// Per-triangle tangent from positions and uvs: xyz = dp/du (not normalized), w = the bitangent sign
// (+1 when -dp/dv is on the side of cross(n, t), n the normal applyNormalMap will be given). Zero when
// the uvs are degenerate (collinear or repeated) or the result is not finite.
inline Vec4 triangleTangent(const Vec3& p0, const Vec3& p1, const Vec3& p2, const Vec2& t0, const Vec2& t1,
                            const Vec2& t2, const Vec3& n) {
  const Vec3 e1 = p1 - p0, e2 = p2 - p0;
  const Vec2 d1 = t1 - t0, d2 = t2 - t0;
  const float det = d1.x * d2.y - d1.y * d2.x;
  // Relative to the uv extent: a determinant that is rounding noise of the uvs is degenerate.
  const float scale = (std::abs(d1.x) + std::abs(d2.x)) * (std::abs(d1.y) + std::abs(d2.y));
  if (!(std::abs(det) > 1e-9f * scale) || !(scale > 0.f)) return Vec4(0.f);
  const float inv = 1.f / det;
  const Vec3 dpdu = (d2.y * e1 - d1.y * e2) * inv;
  const Vec3 dpdv = (d1.x * e2 - d2.x * e1) * inv;
  if (!isFinite(dpdu) || !isFinite(dpdv) || !(glm::dot(dpdu, dpdu) > 0.f)) return Vec4(0.f);
  const float sign = glm::dot(glm::cross(n, dpdu), -dpdv) < 0.f ? -1.f : 1.f;
  return Vec4(dpdu, sign);
}

// The mapped shading normal. tn: the texel decoded to [-1, 1]^3 (2 c - 1); scale multiplies its x and y
// (glTF normalTexture.scale). n: the unit interpolated normal (as the mesh has it, not flipped to a
// side); ng: the geometric normal (either orientation); tangent: xyz any length, w the bitangent sign.
// Returns n itself whenever the frame or the texel cannot give a direction.
inline Vec3 applyNormalMap(Vec3 tn, float scale, const Vec3& n, const Vec3& ng, const Vec4& tangent) {
  Vec3 t(tangent);
  t -= n * glm::dot(n, t);  // Gram-Schmidt against the interpolated normal
  const float tl = glm::length(t);
  if (!(tl > 0.f) || !std::isfinite(tl)) return n;  // degenerate uvs, or a tangent along the normal
  t /= tl;
  const Vec3 b = glm::cross(n, t) * (tangent.w < 0.f ? -1.f : 1.f);
  tn.x *= scale;
  tn.y *= scale;
  Vec3 v = tn.x * t + tn.y * b + tn.z * n;
  const float vl = glm::length(v);
  if (!(vl > 0.f) || !std::isfinite(vl)) return n;  // a (0.5, 0.5, 0.5) texel decodes to zero
  v /= vl;
  // Keep the mapped normal in the geometric hemisphere of the side n is on.
  const Vec3 up = glm::dot(ng, n) >= 0.f ? ng : -ng;
  const float c = glm::dot(v, up);
  if (c < kMinNormalMapCos) {
    v += (kMinNormalMapCos - c) * up;
    const float l = glm::length(v);
    v = l > 0.f ? v / l : n;
  }
  return v;
}

}  // namespace lucent
