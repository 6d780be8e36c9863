#include "renderer/raster/TriangleSetup.h"

#include <cmath>

namespace lucent::raster {

namespace {

inline std::int64_t floorDiv(std::int64_t a, std::int64_t b) {
  std::int64_t q = a / b;
  if ((a % b != 0) && ((a < 0) != (b < 0))) --q;
  return q;
}
inline std::int64_t ceilDiv(std::int64_t a, std::int64_t b) { return -floorDiv(-a, b); }

}  // namespace

ScreenVertex projectVertex(const Vec4& v, const Viewport& vp) {
  const double halfW = 0.5 * vp.width, halfH = 0.5 * vp.height;
  const double iw = 1.0 / static_cast<double>(v.w);
  // Viewport: NDC x in [-1,1] -> [0, width]; y up -> row 0 at the top. (vp.jitter moves the geometry;
  // the raster passes move the samples instead and leave it zero.)
  const double px = (v.x * iw + 1.0) * halfW - vp.jitter.x;
  const double py = (1.0 - v.y * iw) * halfH - vp.jitter.y;
  ScreenVertex s;
  // Round to nearest (inline; the guard band keeps |px| < 2^15 so the value fits).
  s.x = static_cast<std::int32_t>(std::floor(px * kSubPixel + 0.5));
  s.y = static_cast<std::int32_t>(std::floor(py * kSubPixel + 0.5));
  s.invW = static_cast<float>(iw);
  s.key = vp.perspectiveDepth ? static_cast<float>(iw) : static_cast<float>(-v.z * iw);
  return s;
}

SetupResult setupTriangle(const Vec4 v[3], const Viewport& vp, SetupTriangle& out) {
  const ScreenVertex s[3] = {projectVertex(v[0], vp), projectVertex(v[1], vp), projectVertex(v[2], vp)};
  return setupTriangle(s, vp, out);
}

SetupResult setupTriangle(const ScreenVertex s[3], const Viewport& vp, SetupTriangle& out) {
  for (int i = 0; i < 3; ++i) {
    out.x[i] = s[i].x;
    out.y[i] = s[i].y;
    out.invW[i] = s[i].invW;
    out.key[i] = s[i].key;
  }
  // Doubled signed area with the edge-function convention of the tile loop (y down).
  const std::int64_t area = std::int64_t(out.x[1] - out.x[0]) * (out.y[2] - out.y[0]) -
                            std::int64_t(out.y[1] - out.y[0]) * (out.x[2] - out.x[0]);
  if (area == 0) return SetupResult::Degenerate;
  // Counter-clockwise in NDC (y up; the front face, as in OpenGL) is a negative area here (y down).
  const bool front = area < 0;
  if (vp.cullBackfaces && !front) return SetupResult::Backface;
  out.swapped = 0;
  if (area < 0) {
    std::swap(out.x[1], out.x[2]);
    std::swap(out.y[1], out.y[2]);
    std::swap(out.invW[1], out.invW[2]);
    std::swap(out.key[1], out.key[2]);
    out.swapped = 1;
  }
  const std::int64_t minx = std::min({out.x[0], out.x[1], out.x[2]});
  const std::int64_t maxx = std::max({out.x[0], out.x[1], out.x[2]});
  const std::int64_t miny = std::min({out.y[0], out.y[1], out.y[2]});
  const std::int64_t maxy = std::max({out.y[0], out.y[1], out.y[2]});
  // Sample (X, Y, s) sits at X*256 + 128 + offset_s: the pixels that can hold a covered sample.
  constexpr std::int64_t half = kSubPixel / 2;
  std::int64_t x0 = ceilDiv(minx - half - vp.sampleMaxX, kSubPixel);
  std::int64_t x1 = floorDiv(maxx - half - vp.sampleMinX, kSubPixel);
  std::int64_t y0 = ceilDiv(miny - half - vp.sampleMaxY, kSubPixel);
  std::int64_t y1 = floorDiv(maxy - half - vp.sampleMinY, kSubPixel);
  x0 = std::max<std::int64_t>(x0, 0);
  y0 = std::max<std::int64_t>(y0, 0);
  x1 = std::min<std::int64_t>(x1, vp.width - 1);
  y1 = std::min<std::int64_t>(y1, vp.height - 1);
  if (x0 > x1 || y0 > y1) return SetupResult::Degenerate;  // covers no sample position
  out.minX = static_cast<std::int32_t>(x0);
  out.maxX = static_cast<std::int32_t>(x1);
  out.minY = static_cast<std::int32_t>(y0);
  out.maxY = static_cast<std::int32_t>(y1);
  return SetupResult::Emitted;
}

}  // namespace lucent::raster
