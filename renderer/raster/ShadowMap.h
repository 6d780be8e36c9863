#pragma once
// Shadow maps, rendered once per job through the same tile rasterizer as the colour passes (depth only,
// one sample): an orthographic map fitted to the scene bounds for a directional light, a cube map of six
// 90-degree faces for a point light (or an area light's representative centre), one perspective face
// covering the outer cone for a spot light. Lookups compare linear
// light-space depths with a slope-scaled bias (the depth of a receiver varies by texel * tan(theta)
// across one texel, so the bias scales with tan(theta) and with the filter radius) plus a normal offset
// of one texel; soft edges by percentage-closer filtering, and PCSS (blocker search, penumbra from the
// light's size) when the light has a radius.
#include <cstdint>
#include <vector>

#include "renderer/core/Counters.h"
#include "renderer/core/Math.h"

namespace lucent {
class MaterialSet;
}

namespace lucent::raster {

struct Bounds3 {
  Vec3 lo{kInfinity}, hi{-kInfinity};
  void extend(const Vec3& p) { lo = glm::min(lo, p), hi = glm::max(hi, p); }
  bool empty() const { return !(lo.x <= hi.x); }
};

struct Quad;

// The alpha test of cut-out materials, shared by the colour passes and the shadow maps: which triangles
// are tested, and which pixels of a quad the material covers (at each pixel's shading point). Blend
// materials keep a pixel with probability alpha: a hash of the pixel, the triangle and `salt` (the
// pass, or the shadow-map face), so passes average to the blend.
struct AlphaTest {
  const MaterialSet* materials = nullptr;  // null: nothing is tested
  const std::vector<Vec2>* uvs = nullptr;                 // per vertex
  const std::vector<std::uint32_t>* indices = nullptr;    // 3 per triangle
  const std::vector<std::uint32_t>* triMaterial = nullptr;  // per triangle
  std::vector<std::uint8_t> tested;                       // per material
  bool any() const { return materials != nullptr; }
  bool triangle(std::uint32_t prim) const { return materials && tested[(*triMaterial)[prim]]; }
  unsigned keep(const Quad& q, std::uint64_t salt) const;  // bit p: pixel p is covered
};

struct ShadowGeometry {
  const std::vector<Vec3>* positions = nullptr;
  const std::vector<std::uint32_t>* indices = nullptr;
  const std::vector<std::uint32_t>* group = nullptr;  // per triangle
  std::uint32_t excludeGroup = 0xffffffffu;           // the light's own emitter, if any
  const AlphaTest* alpha = nullptr;                   // cut-outs let light through the holes
};

class ShadowMap {
public:
  // Directional light travelling along `dir`. `radius` > 0: angular radius (radians) for PCSS.
  static ShadowMap directional(const Vec3& dir, const Bounds3& scene, int size, float radius);
  // Point light at `pos`. `radius` > 0: the light's radius in world units (PCSS).
  static ShadowMap cube(const Vec3& pos, const Bounds3& scene, int size, float radius);
  // Spot light at `pos` along the unit `axis`, outer cone half-angle `outer` (radians): one perspective
  // face when the cone fits one (outer <= kMaxSpotFace), else a cube map. `radius` as for cube().
  static ShadowMap spot(const Vec3& pos, const Vec3& axis, float outer, const Bounds3& scene, int size, float radius);
  static constexpr float kMaxSpotFace = 1.0472f;  // 60 degrees: a 120-degree face, + margin

  // Renders every face (counts shadow_map_passes per face).
  void render(const ShadowGeometry& geo, Counters& counters);

  // Fraction of the light visible from P (0 = fully shadowed). n: geometric normal facing the light.
  float visibility(const Vec3& P, const Vec3& n, Counters& counters) const;

  int faces() const { return static_cast<int>(faces_.size()); }
  int size() const { return size_; }

private:
  struct Face {
    Mat4 viewProj{1.f};
    Mat4 view{1.f};
    std::vector<float> depth;  // linear light-space depth per texel, +inf where empty
  };
  int faceOf(const Vec3& d) const;
  // Linear depth of P in face f and its texel coordinates.
  bool project(int f, const Vec3& P, float& u, float& v, float& depth) const;
  float texel(int f, int x, int y) const;
  // Depth at texel position (tu, tv) of face f, continuing onto the neighbouring cube face past the
  // border; dRef receives the receiver P's depth in the face the tap landed on.
  float tap(int f, float tu, float tv, const Vec3& P, float& dRef) const;
  float texelWorld(float depth) const;

  // Every face is a perspective projection from pos_ (cube and spot maps; the others are orthographic).
  bool perspective() const { return cube_ || spot_; }

  bool cube_ = false;
  bool spot_ = false;
  float spotTan_ = 0.f;  // spot: tan of the face's half-angle
  int size_ = 0;
  float radius_ = 0.f;
  Vec3 pos_{0.f}, dir_{0.f};
  float near_ = 0.f, far_ = 1.f;  // ortho: the depth range; cube: the projection planes
  float orthoTexel_ = 0.f;
  std::vector<Face> faces_;
};

}  // namespace lucent::raster
