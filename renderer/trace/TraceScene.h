#pragma once
// The narrow ray-query interface over Embree 3. Nothing outside TraceScene.cpp sees an rtc type: the
// device, scene and geometries live behind a pimpl and are released in the right order (RAII).
//
// Triangles are Embree triangle geometries (geomID = shape index; degenerate triangles are dropped at
// build time and counted); spheres are exact user geometries with our own ray-sphere test, so a sphere
// is never tessellated. The scene is built with RTC_SCENE_FLAG_ROBUST (watertight edges and vertices).
#include <bit>
#include <cstdint>
#include <limits>
#include <memory>
#include <optional>

#include "renderer/core/Math.h"
#include "renderer/geometry/Ray.h"
#include "renderer/scene/SceneDesc.h"

namespace lucent {

struct Hit {
  float t = 0.f;
  Vec3 p{0.f};   // hit point: barycentric interpolation of the vertices (triangles), re-projected onto
                 // the surface (spheres), which is more accurate than o + t d
  Vec3 ng{0.f};  // unit geometric normal; for meshes with normals, on the side of the shading normal
  Vec3 ns{0.f};  // unit shading normal: interpolated vertex normals if the mesh has them, else ng
  Vec2 uv{0.f};  // interpolated mesh uvs (0 if none); spheres: (longitude, latitude) in [0, 1]^2
  int shape = -1;     // index into SceneDesc::shapes
  int prim = -1;      // triangle index within the shape's mesh (as in the SceneDesc); 0 for spheres
  int material = -1;  // the shape's material
  // Bound on the absolute rounding error of each coordinate of p (pbrt's pError): ray origins are offset
  // by it, so offsets follow the precision of the hit instead of a fixed epsilon.
  Vec3 pError{0.f};
  // Outward unit normal if the shape is closed (a sphere, or a mesh whose every edge is shared by two
  // consistently wound triangles), else 0. A ray leaving into the interior of a closed shape must hit
  // something; if it misses, it escaped through a crack (counted in escaped_rays).
  Vec3 closedOutward{0.f};
};

// Sphere (u, v) for a unit direction n from the centre: u = longitude around +y, v = 0 at the +y pole.
Vec2 sphereUv(const Vec3& n);

// Wächter & Binder ("A Fast and Robust Method for Avoiding Self-Intersection", Ray Tracing Gems ch. 6):
// moves p off the surface along n (which must point to the side the new ray leaves into) by a fixed
// number of float ulps of each coordinate, i.e. an offset that scales with the magnitude of p; a small
// absolute offset near the origin where ulps vanish. No scene-dependent epsilon.
Vec3 offsetRayOrigin(const Vec3& p, const Vec3& n);
// pbrt-v4's OffsetRayOrigin: moves p along n by the projection of its error box (pError per coordinate)
// onto n and rounds away from p, so the new origin is provably on n's side of the surface. Prefer this
// (through spawnRay) for hit points: it scales with the hit's real precision at any distance from the
// origin and at any scene scale.
inline Vec3 offsetRayOrigin(const Vec3& p, const Vec3& n, const Vec3& pError);

// A ray leaving the hit in direction dir (unit), offset to the side dir points to.
Ray spawnRay(const Hit& hit, const Vec3& dir);
// A shadow ray from the hit towards a point at distance dist along the unit direction dir; it stops
// short of the target by a relative margin so that the target surface itself never occludes.
Ray spawnShadowRay(const Hit& hit, const Vec3& dir, float dist);
// pbrt's gamma(n) = n eps / (1 - n eps), eps = 2^-24: the bound of n successive float roundings.
constexpr float gammaBound(int n) {
  constexpr float eps = 0x1p-24f;
  return (float(n) * eps) / (1.f - float(n) * eps);
}

// std::nextafter(v, +inf) and std::nextafter(v, -inf), bit for bit, inline: the libm call was 3 % of a
// path's instructions (three calls per offset, three offsets per path vertex).
inline float nextFloatUp(float v) {
  if (!(v < kInfinity)) return v;  // +inf and NaN
  if (v == 0.f) return std::numeric_limits<float>::denorm_min();
  const auto bits = std::bit_cast<std::uint32_t>(v);
  return std::bit_cast<float>(v > 0.f ? bits + 1u : bits - 1u);
}
inline float nextFloatDown(float v) { return -nextFloatUp(-v); }

inline Vec3 offsetRayOrigin(const Vec3& p, const Vec3& n, const Vec3& pError) {
  const float d = glm::dot(absComponents(n), pError);
  const Vec3 offset = d * n;
  Vec3 po = p + offset;
  for (int k = 0; k < 3; ++k) {
    if (offset[k] > 0.f)
      po[k] = nextFloatUp(po[k]);
    else if (offset[k] < 0.f)
      po[k] = nextFloatDown(po[k]);
  }
  return po;
}

// The same from an origin that is already offset (see offsetRayOrigin). Inline, as shadowRayTo: one
// of each per shadow ray, and out of line they cost two calls and two Ray copies.
[[gnu::always_inline]] inline Ray shadowRayFrom(const Vec3& origin, const Vec3& dir, float dist) {
  Ray r;
  r.o = origin;
  r.d = dir;
  r.tmin = 0.f;
  r.tmax = kInfinity;
  if (std::isfinite(dist)) {
    // The target (a point on a light) carries the rounding error of its own coordinates; stop a
    // relative margin short of it so the emitter's own surface never counts as an occluder.
    // That error is a few ulps of the target's coordinates (16 ulps ~ 2e-6 |p| here), not a fixed
    // fraction of the coordinates' magnitude far beyond it: a margin of 1e-5 |p| stops shadow rays a
    // whole unit short of their light at 1e5 from the origin and misses occluders next to the light.
    const Vec3 target = origin + dist * dir;
    const float scale = std::max(maxComponent(absComponents(target)), maxComponent(absComponents(origin)));
    r.tmax = std::max(0.f, dist - std::max(1e-4f * dist, 2e-6f * scale));
  }
  return r;
}

// A shadow ray from the offset origin towards the target that a light sample found from `sampledFrom`
// (target = sampledFrom + dist * dir; dist may be infinite for directional and environment lights).
[[gnu::always_inline]] inline Ray shadowRayTo(const Vec3& origin, const Vec3& sampledFrom, const Vec3& dir, float dist) {
  if (!std::isfinite(dist)) return shadowRayFrom(origin, dir, dist);
  const Vec3 v = sampledFrom + dist * dir - origin;
  const float len = glm::length(v);
  if (!(len > 0.f)) return shadowRayFrom(origin, dir, 0.f);
  return shadowRayFrom(origin, v / len, len);
}

class MaterialSet;

class MemoryBudget;

class TraceScene {
public:
  // Builds the BVH (Embree runs its build on TBB). Throws Error on an Embree failure. With `alpha`
  // (the plan has alpha_test), meshes of alpha-tested materials get Embree filter functions that let
  // every ray (camera, bounce, shadow) pass through the points they do not cover; other geometry has
  // none, so opaque geometry pays nothing. `alpha` must outlive the TraceScene.
  // `budget` (nullptr: none): Embree's allocations are charged to it through the device's memory
  // monitor, and refused past it (SceneError OverMemoryBudget).
  explicit TraceScene(const SceneDesc& scene, const MaterialSet* alpha = nullptr, MemoryBudget* budget = nullptr);
  ~TraceScene();
  TraceScene(const TraceScene&) = delete;
  TraceScene& operator=(const TraceScene&) = delete;

  // Closest hit in (ray.tmin, ray.tmax). Rays with a NaN/Inf origin or direction, or an empty
  // interval, are filtered here and never reach Embree (they miss).
  std::optional<Hit> intersect(const Ray& ray) const;
  // Closest hits of n <= kPacketSize rays at once through Embree's 16-wide packet kernel. Each lane's
  // answer depends on its own ray only, never on the other lanes or on n, so callers may group rays
  // freely. coherent: rays of similar origin and direction (camera rays), for Embree's coherent
  // traversal; bounce rays are not.
  static constexpr int kPacketSize = 16;
  void intersectPacket(const Ray* rays, int n, std::optional<Hit>* hits, bool coherent = true) const;
  // Any hit in (ray.tmin, ray.tmax).
  bool occluded(const Ray& ray) const;
  // occluded() of n <= kPacketSize rays through the 16-wide packet kernel: occluded[i] for rays[i]; a
  // lane's answer depends on its own ray only. An invalid ray (see intersect) is not occluded.
  void occludedPacket(const Ray* rays, int n, bool* occluded) const;

  // The packet width of TraceScenes built from now on, for tests and benchmarks: 4, 8 or 16 lanes, 1 for
  // single-ray queries (rtcIntersect1 / rtcOccluded1 one ray at a time), 0 for the default (the widest
  // the CPU runs natively). Every width gives the same answers; only the speed differs.
  static void forcePacketWidth(int width);
  int packetWidth() const;

  double buildSeconds() const;
  std::size_t memoryBytes() const;            // peak bytes Embree allocated (device memory monitor)
  std::uint64_t degeneratePrimitives() const;  // triangles dropped at build time
  std::size_t primitiveCount() const;          // triangles + spheres in the BVH
  // Bounding sphere of the scene geometry (for environment lights and ray offsets of far targets).
  Vec3 boundsCenter() const;
  float boundsRadius() const;

private:
  void hitRecord(const Ray& ray, float tfar, unsigned geomID, unsigned primID, float u, float v, Hit& h) const;
  template <int W>
  void intersectChunk(const Ray* rays, int n, std::optional<Hit>* hits, bool coherent) const;
  template <int W>
  void occludedChunk(const Ray* rays, int n, bool* occluded) const;
  struct Impl;
  std::unique_ptr<Impl> impl_;
};

}  // namespace lucent
