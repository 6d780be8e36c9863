#include "renderer/raster/Clipper.h"

namespace lucent::raster {

namespace {

// Signed distance to the plane, positive inside.
inline float planeDistance(const Vec4& c, std::uint32_t plane, const ClipParams& p) {
  switch (plane) {
    case kClipW:
      return c.w - p.wEpsilon;
    case kClipNear:
      return p.depthPlanesInW ? c.w - p.nearW : c.z + c.w;
    case kClipFar:
      return p.depthPlanesInW ? p.farW - c.w : c.w - c.z;
    case kClipLeft:
      return c.x + p.guardX * c.w;
    case kClipRight:
      return p.guardX * c.w - c.x;
    case kClipBottom:
      return c.y + p.guardY * c.w;
    default:
      return p.guardY * c.w - c.y;  // kClipTop
  }
}

}  // namespace

int clipPolygon(const ClipVertex in[3], std::uint32_t orCodes, const ClipParams& p, ClipVertex out[kMaxClipVertices]) {
  ClipVertex bufA[kMaxClipVertices], bufB[kMaxClipVertices];
  ClipVertex* src = bufA;
  ClipVertex* dst = bufB;
  int n = 3;
  for (int i = 0; i < 3; ++i) src[i] = in[i];
  // W first: after it every vertex has w > 0 and the other planes are well defined.
  for (std::uint32_t plane = kClipW; plane <= kClipTop; plane <<= 1) {
    if (!(orCodes & plane)) continue;
    int m = 0;
    for (int i = 0; i < n; ++i) {
      const ClipVertex& a = src[i];
      const ClipVertex& b = src[(i + 1) % n];
      const float da = planeDistance(a.clip, plane, p), db = planeDistance(b.clip, plane, p);
      const bool ina = da >= 0.f, inb = db >= 0.f;
      if (ina) dst[m++] = a;
      if (ina != inb) {
        // Interpolate from the inside vertex so the same edge gives the same point from both triangles
        // sharing it (watertight clipping).
        const ClipVertex& s = ina ? a : b;
        const ClipVertex& e = ina ? b : a;
        const float ds = ina ? da : db, de = ina ? db : da;
        const float t = ds / (ds - de);
        ClipVertex v;
        v.clip = s.clip + t * (e.clip - s.clip);
        v.bary = s.bary + t * (e.bary - s.bary);
        dst[m++] = v;
      }
    }
    n = m;
    std::swap(src, dst);
    if (n < 3) return 0;
  }
  for (int i = 0; i < n; ++i) out[i] = src[i];
  return n;
}

}  // namespace lucent::raster
