#pragma once
// Homogeneous clipping of triangles in clip space, before the perspective divide (Blinn & Newell 1978;
// Sutherland-Hodgman per plane). Triangles are clipped against w > epsilon, the near (z > -w) and far
// (z < w) planes, so nothing is ever projected through the eye; in x and y only against a guard band
// (|x| <= g w, |y| <= g w) far outside the viewport: a triangle inside the guard band is never cut, the
// rasterizer's bounding box does the screen clipping, and the guard band keeps the fixed-point edge
// functions within range.
//
// Every clipped vertex carries the barycentric coordinates of the ORIGINAL triangle. Clip-space
// positions are affine in object space, so linear interpolation along an edge in clip space is the
// perspective-correct interpolation of every attribute: the rasterizer interpolates these barycentrics
// (divided by w) and reconstructs any attribute from the original vertices.
#include <cstdint>

#include "renderer/core/Math.h"

namespace lucent::raster {

struct ClipVertex {
  Vec4 clip;  // homogeneous clip-space position
  Vec3 bary;  // barycentrics in the original triangle
};

// 3 vertices + one per clip plane at most.
inline constexpr int kMaxClipVertices = 3 + 7;

// Outcode bits, one per plane.
enum ClipPlane : std::uint32_t {
  kClipW = 1,
  kClipNear = 2,
  kClipFar = 4,
  kClipLeft = 8,
  kClipRight = 16,
  kClipBottom = 32,
  kClipTop = 64
};

struct ClipParams {
  float guardX = 1.f;  // guard band half-extent in NDC x (>= 1)
  float guardY = 1.f;
  float wEpsilon = 1e-6f;  // the w > epsilon plane: keeps 1/w finite even for an orthographic camera
  // Perspective projections: clip near/far as the planes w = nearW and w = farW (w is the view depth).
  // Far/near ratios of 1e6+ make GL's z_clip +- w the difference of two nearly equal floats (the far
  // plane would land percents off); w - nearW and farW - w are exact. Off: the GL planes z = -w, z = w.
  bool depthPlanesInW = false;
  float nearW = 0.f, farW = 0.f;
};

inline std::uint32_t outcode(const Vec4& c, const ClipParams& p) {
  std::uint32_t code = 0;
  if (!(c.w > p.wEpsilon)) code |= kClipW;  // also catches NaN
  if (p.depthPlanesInW) {
    if (!(c.w >= p.nearW)) code |= kClipNear;
    if (!(c.w <= p.farW)) code |= kClipFar;
  } else {
    if (!(c.z >= -c.w)) code |= kClipNear;
    if (!(c.z <= c.w)) code |= kClipFar;
  }
  if (!(c.x >= -p.guardX * c.w)) code |= kClipLeft;
  if (!(c.x <= p.guardX * c.w)) code |= kClipRight;
  if (!(c.y >= -p.guardY * c.w)) code |= kClipBottom;
  if (!(c.y <= p.guardY * c.w)) code |= kClipTop;
  return code;
}

// Clips triangle `in` (whose outcodes are not all zero and do not share a bit) and writes the convex
// polygon to `out`. Returns the vertex count (0 if nothing is left, else >= 3).
int clipPolygon(const ClipVertex in[3], std::uint32_t orCodes, const ClipParams& p, ClipVertex out[kMaxClipVertices]);

}  // namespace lucent::raster
