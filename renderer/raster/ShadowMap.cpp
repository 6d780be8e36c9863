#include "renderer/raster/ShadowMap.h"

#include <glm/gtc/matrix_transform.hpp>

#include <cmath>

#include "renderer/core/Rng.h"
#include "renderer/raster/TileRasterizer.h"
#include "renderer/shading/Materials.h"

namespace lucent::raster {

namespace {

// Depth-only shader: copies the tile's depth keys into the face map, converted to linear depth.
struct DepthShader {
  static constexpr bool kNeedsBary = false;
  std::vector<float>* out;
  int size;
  bool perspective;
  float n, f;
  const AlphaTest* alpha = nullptr;
  std::uint64_t face = 0;
  bool anyAlphaTested() const { return alpha != nullptr; }
  bool alphaTested(const SetupTriangle& t) const { return alpha->triangle(t.prim); }
  unsigned alphaKeep(const Quad& q, TileContext&) const { return alpha->keep(q, 0x5eed0000u + face); }
  void beginTile(TileContext&) {}
  void quad(const Quad&, TileContext&) {}
  void endTile(TileContext& ctx) {
    for (int y = ctx.y0; y < ctx.y1; ++y)
      for (int x = ctx.x0; x < ctx.x1; ++x) {
        const float key = ctx.depth->at(x - ctx.x0, y - ctx.y0, 0);
        float d = kInfinity;
        if (key != DepthBuffer::kClear) d = perspective ? 1.f / key : 0.5f * (-key * (f - n) + f + n);
        (*out)[std::size_t(y) * size + x] = d;
      }
  }
};

// Poisson-like fixed tap set on the unit disk (a 16-point spiral, Vogel 1979): even coverage, no grid
// aliasing in the penumbra.
struct Taps {
  Vec2 p[16];
  Taps() {
    const float golden = 2.39996323f;
    for (int i = 0; i < 16; ++i) {
      const float r = std::sqrt((i + 0.5f) / 16.f), a = i * golden;
      p[i] = Vec2(r * std::cos(a), r * std::sin(a));
    }
  }
};
const Taps kTaps;

}  // namespace

ShadowMap ShadowMap::directional(const Vec3& dir, const Bounds3& scene, int size, float radius) {
  ShadowMap m;
  m.cube_ = false;
  m.size_ = std::max(16, size);
  m.radius_ = std::max(0.f, radius);
  m.dir_ = glm::normalize(dir);
  const Vec3 lo = scene.empty() ? Vec3(-1) : scene.lo, hi = scene.empty() ? Vec3(1) : scene.hi;
  const Vec3 c = 0.5f * (lo + hi);
  const float R = std::max(1e-6f, 0.5f * glm::length(hi - lo));
  const Vec3 up = std::abs(m.dir_.y) < 0.99f ? Vec3(0, 1, 0) : Vec3(1, 0, 0);
  const Mat4 view = glm::lookAt(c - 2.f * R * m.dir_, c, up);
  Vec3 vlo(kInfinity), vhi(-kInfinity);
  for (int i = 0; i < 8; ++i) {
    const Vec3 p((i & 1) ? hi.x : lo.x, (i & 2) ? hi.y : lo.y, (i & 4) ? hi.z : lo.z);
    const Vec3 v = Vec3(view * Vec4(p, 1.f));
    vlo = glm::min(vlo, v), vhi = glm::max(vhi, v);
  }
  // A little margin so geometry on the bounds is not clipped by the box.
  const float pad = 1e-3f * R;
  vlo -= Vec3(pad), vhi += Vec3(pad);
  m.near_ = -vhi.z;
  m.far_ = -vlo.z;
  const Mat4 proj = glm::ortho(vlo.x, vhi.x, vlo.y, vhi.y, m.near_, m.far_);
  m.orthoTexel_ = std::max(vhi.x - vlo.x, vhi.y - vlo.y) / m.size_;
  m.faces_.resize(1);
  m.faces_[0].view = view;
  m.faces_[0].viewProj = proj * view;
  return m;
}

ShadowMap ShadowMap::cube(const Vec3& pos, const Bounds3& scene, int size, float radius) {
  ShadowMap m;
  m.cube_ = true;
  m.size_ = std::max(16, size);
  m.radius_ = std::max(0.f, radius);
  m.pos_ = pos;
  float far = 1.f;
  if (!scene.empty())
    for (int i = 0; i < 8; ++i) {
      const Vec3 p((i & 1) ? scene.hi.x : scene.lo.x, (i & 2) ? scene.hi.y : scene.lo.y,
                   (i & 4) ? scene.hi.z : scene.lo.z);
      far = std::max(far, glm::length(p - pos));
    }
  m.far_ = far * 1.01f;
  // 1/w depth keeps its relative precision at any distance, so the near plane can be tiny.
  m.near_ = m.far_ * 1e-5f;
  const Mat4 proj = glm::perspective(glm::radians(90.f), 1.f, m.near_, m.far_);
  static const Vec3 axes[6] = {{1, 0, 0}, {-1, 0, 0}, {0, 1, 0}, {0, -1, 0}, {0, 0, 1}, {0, 0, -1}};
  static const Vec3 ups[6] = {{0, -1, 0}, {0, -1, 0}, {0, 0, 1}, {0, 0, -1}, {0, -1, 0}, {0, -1, 0}};
  m.faces_.resize(6);
  for (int f = 0; f < 6; ++f) {
    m.faces_[f].view = glm::lookAt(pos, pos + axes[f], ups[f]);
    m.faces_[f].viewProj = proj * m.faces_[f].view;
  }
  return m;
}

ShadowMap ShadowMap::spot(const Vec3& pos, const Vec3& axis, float outer, const Bounds3& scene, int size,
                          float radius) {
  if (!(outer <= kMaxSpotFace)) return cube(pos, scene, size, radius);
  // The cube map's depth range, and one face around the axis: the outer cone plus a margin, so that the
  // filter taps at the cone's edge (where the falloff reaches 0) still read the map.
  ShadowMap m = cube(pos, scene, size, radius);
  m.cube_ = false;
  m.spot_ = true;
  const float half = std::min(outer * 1.05f + 0.01f, kMaxSpotFace * 1.05f + 0.01f);
  m.spotTan_ = std::tan(half);
  const Vec3 a = glm::normalize(axis);
  const Vec3 up = std::abs(a.y) < 0.99f ? Vec3(0, 1, 0) : Vec3(1, 0, 0);
  const Mat4 proj = glm::perspective(2.f * half, 1.f, m.near_, m.far_);
  m.faces_.resize(1);
  m.faces_[0].view = glm::lookAt(pos, pos + a, up);
  m.faces_[0].viewProj = proj * m.faces_[0].view;
  m.dir_ = a;
  return m;
}

void ShadowMap::render(const ShadowGeometry& geo, Counters& counters) {
  const std::size_t nTri = geo.indices->size() / 3;
  TileRasterizer tr(size_, size_, 1, nTri);
  std::vector<Vec4> clip(geo.positions->size());
  for (std::size_t f = 0; f < faces_.size(); ++f) {
    Face& face = faces_[f];
    face.depth.assign(std::size_t(size_) * size_, kInfinity);
    const Mat4 vp = face.viewProj;
    tbb::parallel_for(tbb::blocked_range<std::size_t>(0, clip.size(), 4096), [&](const auto& r) {
      for (std::size_t i = r.begin(); i < r.end(); ++i) clip[i] = vp * Vec4((*geo.positions)[i], 1.f);
    });
    GeometryInput in;
    in.clip = clip.data();
    in.indices = geo.indices->data();
    in.triangles = nTri;
    in.group = geo.group ? geo.group->data() : nullptr;
    in.excludeGroup = geo.excludeGroup;
    if (perspective()) in.nearW = near_, in.farW = far_;
    in.vertices = clip.size();
    Counters scratch;  // the light's triangles are not the camera's: keep them out of the job counters
    tr.geometry(in, Vec2(0.f), perspective(), false, scratch);
    DepthShader sh{&face.depth, size_, perspective(), near_, far_,
                   geo.alpha && geo.alpha->any() ? geo.alpha : nullptr, f};
    tr.rasterize(sh, scratch);
    counters.add(Counters::shadow_map_passes);
  }
}

unsigned AlphaTest::keep(const Quad& q, std::uint64_t salt) const {
  const std::uint32_t prim = q.tri->prim;
  const int material = int((*triMaterial)[prim]);
  const std::uint32_t* tri = &(*indices)[3 * std::size_t(prim)];
  const Vec2 &t0 = (*uvs)[tri[0]], &t1 = (*uvs)[tri[1]], &t2 = (*uvs)[tri[2]];
  unsigned keep = 0;
  for (int p = 0; p < 4; ++p) {
    if (!q.mask[p]) continue;
    const Vec3& b = q.bary[p];
    const Vec2 uv = b.x * t0 + b.y * t1 + b.z * t2;
    const std::uint64_t h = hashValues(std::uint64_t(q.x + (p & 1)), std::uint64_t(q.y + (p >> 1)), salt, prim);
    if (materials->covered(material, uv, float(h >> 40) * 0x1p-24f)) keep |= 1u << p;
  }
  return keep;
}

int ShadowMap::faceOf(const Vec3& d) const {
  const Vec3 a = glm::abs(d);
  if (a.x >= a.y && a.x >= a.z) return d.x >= 0 ? 0 : 1;
  if (a.y >= a.z) return d.y >= 0 ? 2 : 3;
  return d.z >= 0 ? 4 : 5;
}

bool ShadowMap::project(int f, const Vec3& P, float& u, float& v, float& depth) const {
  const Vec4 c = faces_[f].viewProj * Vec4(P, 1.f);
  if (!(c.w > 0.f)) return false;
  u = (c.x / c.w + 1.f) * 0.5f * size_;
  v = (1.f - c.y / c.w) * 0.5f * size_;
  depth = perspective() ? c.w : -(faces_[f].view * Vec4(P, 1.f)).z;
  return std::isfinite(u) && std::isfinite(v);
}

float ShadowMap::texel(int f, int x, int y) const {
  x = std::clamp(x, 0, size_ - 1);
  y = std::clamp(y, 0, size_ - 1);
  return faces_[f].depth[std::size_t(y) * size_ + x];
}

float ShadowMap::tap(int f, float tu, float tv, const Vec3& P, float& dRef) const {
  if (!cube_ || (tu >= 0.f && tv >= 0.f && tu < size_ && tv < size_))
    return texel(f, int(std::floor(tu)), int(std::floor(tv)));
  // A filter tap past the edge of a cube face continues on the neighbouring face: back to a direction
  // from the light (the face's view rotation transposed), pick that direction's face, and compare the
  // receiver's depth along that face's axis.
  const Vec3 dv(2.f * tu / size_ - 1.f, 1.f - 2.f * tv / size_, -1.f);
  const Mat4& V = faces_[f].view;
  const Vec3 dir(V[0][0] * dv.x + V[0][1] * dv.y + V[0][2] * dv.z, V[1][0] * dv.x + V[1][1] * dv.y + V[1][2] * dv.z,
                 V[2][0] * dv.x + V[2][1] * dv.y + V[2][2] * dv.z);
  const int g = faceOf(dir);
  const Vec4 c = faces_[g].viewProj * Vec4(pos_ + dir, 1.f);
  if (!(c.w > 0.f)) return texel(f, int(std::floor(tu)), int(std::floor(tv)));
  const float u = (c.x / c.w + 1.f) * 0.5f * size_, v = (1.f - c.y / c.w) * 0.5f * size_;
  dRef = -(faces_[g].view * Vec4(P, 1.f)).z;
  return texel(g, int(std::floor(u)), int(std::floor(v)));
}

float ShadowMap::texelWorld(float depth) const {
  if (cube_) return 2.f * depth / size_;
  if (spot_) return 2.f * spotTan_ * depth / size_;
  return orthoTexel_;
}

float ShadowMap::visibility(const Vec3& Pin, const Vec3& n, Counters& counters) const {
  if (faces_.empty()) return 1.f;
  counters.add(Counters::shadow_map_lookups);
  const Vec3 toLight = perspective() ? glm::normalize(pos_ - Pin) : -dir_;
  const float cosT = std::clamp(std::abs(glm::dot(n, toLight)), 1e-3f, 1.f);
  const float tanT = std::min(std::sqrt(std::max(0.f, 1.f - cosT * cosT)) / cosT, 100.f);
  const int f = cube_ ? faceOf(Pin - pos_) : 0;
  float u, v, d;
  if (!project(f, Pin, u, v, d)) return 1.f;
  const float T = texelWorld(d);
  // Normal offset: move the lookup point one texel off the surface, towards the light's side.
  const Vec3 nl = glm::dot(n, toLight) >= 0.f ? n : -n;
  const Vec3 P = Pin + nl * T;
  if (!project(f, P, u, v, d)) return 1.f;
  if (u < 0.f || v < 0.f || u >= size_ || v >= size_) {
    // Outside the fitted box nothing casts a shadow; outside a spot's face its light does not reach.
    if (!cube_) return 1.f;
  }

  // Filter radius in texels.
  float radiusTexels = 1.f;
  if (radius_ > 0.f) {
    // PCSS step 1, blocker search over the region the light's extent covers from P.
    const float lightWorld = perspective() ? radius_ : std::tan(std::min(radius_, 1.2f)) * d;
    const float search = std::clamp(lightWorld / T, 1.f, 24.f);
    float sum = 0.f;
    int count = 0;
    for (int i = 0; i < 16; i += 2) {  // 8 taps suffice to estimate the mean blocker depth
      const Vec2& t = kTaps.p[i];
      const float tu = u + t.x * search, tv = v + t.y * search;
      float dRef = d;
      const float z = tap(f, tu, tv, P, dRef);
      const float bias = T * (1.5f + search * 0.5f) * tanT + 1e-5f * d;
      if (z < dRef - bias) sum += z * (d / dRef), ++count;  // blocker depth in face f's terms
    }
    if (count == 0) return 1.f;
    const float blocker = sum / count;
    // Step 2, penumbra width from similar triangles: w = size * (d_receiver - d_blocker) / d_blocker.
    const float w =
        perspective() ? radius_ * (d - blocker) / std::max(blocker, 1e-6f) : std::tan(std::min(radius_, 1.2f)) * (d - blocker);
    radiusTexels = std::clamp(w / T, 1.f, 24.f);
  }
  // Percentage-closer filtering over the disk of that radius; the bias grows with the tap distance since
  // the receiver's own depth changes by T * tan(theta) per texel.
  float lit = 0.f;
  for (const Vec2& t : kTaps.p) {
    const float tu = u + t.x * radiusTexels, tv = v + t.y * radiusTexels;
    float dRef = d;
    const float z = tap(f, tu, tv, P, dRef);
    const float bias = T * (1.5f + glm::length(t) * radiusTexels) * tanT + 1e-5f * d;
    if (!(z < dRef - bias)) lit += 1.f;
  }
  return lit / 16.f;
}

}  // namespace lucent::raster
