#pragma once
// Triangle setup: perspective divide, viewport transform, snapping to fixed point (8 sub-pixel bits),
// orientation / back-face test and the sample bounding box. The edge functions themselves are formed in
// the tile loop from the snapped vertices (cheap, and they stay in registers there).
#include <cstdint>

#include "renderer/core/Math.h"
#include "renderer/raster/Clipper.h"

namespace lucent::raster {

inline constexpr int kSubPixelBits = 8;
inline constexpr int kSubPixel = 1 << kSubPixelBits;  // fixed-point units per pixel

struct Viewport {
  int width = 1, height = 1;
  Vec2 jitter{0.f};                    // sub-pixel shift of the sample grid for this pass, pixels
  int sampleMinX = 0, sampleMaxX = 0;  // extreme MSAA sample offsets from the pixel centre, fixed point
  int sampleMinY = 0, sampleMaxY = 0;
  bool perspectiveDepth = true;  // depth key 1/w (perspective) or -z/w (orthographic)
  bool cullBackfaces = false;
};

// A triangle ready to rasterize. Vertices are in setup order: counter-clockwise on screen (y down) so
// that the doubled area is positive; `swapped` records whether vertices 1 and 2 were exchanged.
struct SetupTriangle {
  std::int32_t x[3], y[3];              // fixed-point screen position (pixel * 256), the jitter already applied
  float invW[3];                        // 1/w: screen-linear, for perspective-correct interpolation
  float key[3];                         // depth key, screen-linear, greater = nearer (reversed depth)
  std::int32_t minX, minY, maxX, maxY;  // pixels whose samples may be covered (inclusive, clamped)
  std::uint32_t prim;                   // index of the original triangle
  std::int32_t clipRef;                 // -1: the original vertices; else first of 3 barycentric rows in the chunk
  std::uint8_t swapped;
};

enum class SetupResult { Emitted, Backface, Degenerate };

// A vertex after the divide and the viewport (computed once per vertex for unclipped triangles, like a
// GPU's post-transform vertex cache; clipped polygons project their new vertices on the fly).
struct ScreenVertex {
  std::int32_t x, y;  // fixed point
  float invW, key;
};
ScreenVertex projectVertex(const Vec4& v, const Viewport& vp);
SetupResult setupTriangle(const ScreenVertex s[3], const Viewport& vp, SetupTriangle& out);

// `v` are clip-space vertices with w > epsilon, inside the guard band. On success fills `out` (except
// prim/clipRef, set by the caller).
SetupResult setupTriangle(const Vec4 v[3], const Viewport& vp, SetupTriangle& out);

}  // namespace lucent::raster
