#pragma once
// What every trace kernel shares: the prepared scene it reads, and the per-tile sample loop. A kernel
// is a pure function of (scene, pixel, sample index, seed): it owns no state that outlives a sample, so
// tiles run in any order on any thread and sample ranges split and merge exactly.
#include <cstdint>

#include "renderer/core/Counters.h"
#include "renderer/core/Parallel.h"
#include "renderer/core/Sampler.h"
#include "renderer/geometry/Camera.h"
#include "renderer/geometry/Frame.h"
#include "renderer/image/Film.h"
#include "renderer/scene/Plan.h"
#include "renderer/shading/Lights.h"
#include "renderer/shading/Materials.h"
#include "renderer/shading/NormalMap.h"
#include "renderer/trace/TraceScene.h"

namespace lucent {

struct TraceContext {
  const SceneDesc& scene;
  const TraceScene& geometry;
  const MaterialSet& materials;
  const LightSet& lights;
  const Plan& plan;
  const Camera& camera;
};

// Adds samples [first, first + count) of every pixel of `tile` to the film. The film pixel of a sample
// depends only on the pixel; the sample is dropped (and counted) if it is not finite. A film that holds
// only part of the frame (a tile of a split job) has its pixel (0, 0) at frame pixel (filmX0, filmY0).
//
// A kernel that traces packets of paths (LiPacket) gets them in packets of TraceScene::kPacketSize: the
// (pixel, sample) pairs are taken in the same order as one at a time (a pixel's samples in index order,
// then the next pixel), so the film sees the same sequence of samples, and a path's radiance does not
// depend on the other paths of its packet, so the image does not depend on the grouping.
template <typename Kernel>
void renderTile(const Kernel& kernel, const TraceContext& ctx, const Tile& tile, std::uint64_t first,
                std::uint32_t count, Film& film, Counters& counters, int filmX0 = 0, int filmY0 = 0) {
  const RenderSettings& rs = ctx.scene.render;
  Sampler sampler(rs.sampler, rs.seed);
  const bool jitter = ctx.plan.has(Effect::Antialiasing);
  const bool clamp = rs.clamp.has_value();
  const float clampValue = clamp ? *rs.clamp : kInfinity;
  const auto addSample = [&](int x, int y, Color L, std::uint64_t index) {
    if (!isFinite(L)) {
      counters.add(Counters::nan_samples);
      return;
    }
    if (clamp) {
      const float m = maxComponent(L);
      if (m > clampValue) L *= clampValue / m;
    }
    film.addSample(x - filmX0, y - filmY0, L, index);
  };
  // The camera ray of the current sample. The pixel jitter is always drawn so that later dimensions do
  // not shift with the plan.
  const auto cameraRay = [&](int x, int y) {
    const Vec2 j = sampler.getFirst2D();
    const Vec2 offset = jitter ? j : Vec2(0.5f);
    counters.add(Counters::camera_rays);
    counters.add(Counters::samples);
    return ctx.camera.generateRay(static_cast<float>(x) + offset.x, static_cast<float>(y) + offset.y);
  };
  if constexpr (requires(const Ray* r, Sampler* sp, Color* L) { kernel.LiPacket(r, sp, 1, L, counters); }) {
    constexpr int kN = TraceScene::kPacketSize;
    int laneX[kN], laneY[kN];
    std::uint64_t laneIndex[kN];
    Sampler samplers[kN];
    Ray rays[kN];
    Color L[kN];
    int n = 0;
    const auto flush = [&] {
      kernel.LiPacket(rays, samplers, n, L, counters);
      for (int i = 0; i < n; ++i) addSample(laneX[i], laneY[i], L[i], laneIndex[i]);
      n = 0;
    };
    for (int y = tile.y0; y < tile.y1; ++y) {
      for (int x = tile.x0; x < tile.x1; ++x) {
        sampler.startPixel(x, y);
        for (std::uint32_t s = 0; s < count; ++s) {
          sampler.startSample(first + s);
          rays[n] = cameraRay(x, y);
          laneX[n] = x, laneY[n] = y, laneIndex[n] = first + s;
          samplers[n] = sampler;
          if (++n == kN) flush();
        }
      }
    }
    if (n > 0) flush();
  } else {
    for (int y = tile.y0; y < tile.y1; ++y) {
      for (int x = tile.x0; x < tile.x1; ++x) {
        sampler.startPixel(x, y);
        for (std::uint32_t s = 0; s < count; ++s) {
          sampler.startSample(first + s);
          const Ray ray = cameraRay(x, y);
          addSample(x, y, kernel.Li(ray, sampler, counters), first + s);
        }
      }
    }
  }
}

// The shading frame at a hit. Two-sided opaque surfaces shade the side the ray arrives from (both
// normals flipped towards wo); a dielectric keeps the true side, to know whether the ray enters or
// leaves. An interpolated normal facing away from wo on an opaque surface falls back to the geometric one.
struct ShadingFrame {
  Vec3 ng, ns;
  Frame frame;
  bool opaque;
};
inline ShadingFrame orientShadingFrame(const Bsdf& bsdf, const Vec3& wo, Vec3 ng, Vec3 ns) {
  const bool opaque = !bsdf.isTransmissive();
  if (opaque && glm::dot(wo, ng) < 0.f) {
    ng = -ng;
    ns = -ns;
  }
  if (opaque && glm::dot(wo, ns) <= 0.f) ns = ng;
  return {ng, ns, Frame::fromNormal(ns), opaque};
}

// The shading normal at a hit: the interpolated normal, through the material's normal map if it has
// one (shading/NormalMap.h keeps it finite and above the geometric surface).
// Barycentrics (b1, b2) of p in triangle `prim` of mesh m (p on the triangle, up to rounding): the
// kernels recompute them only where a material needs them, so opaque plain hits carry nothing extra.
inline Vec2 meshBarycentrics(const TriangleMesh& m, int prim, const Vec3& p) {
  const std::uint32_t* i = &m.indices[3 * std::size_t(prim)];
  const Vec3 a = m.positions[i[0]], v0 = m.positions[i[1]] - a, v1 = m.positions[i[2]] - a, v2 = p - a;
  const float d00 = glm::dot(v0, v0), d01 = glm::dot(v0, v1), d11 = glm::dot(v1, v1);
  const float d20 = glm::dot(v2, v0), d21 = glm::dot(v2, v1);
  const float den = d00 * d11 - d01 * d01;
  if (!(std::abs(den) > 0.f)) return Vec2(1.f / 3.f);
  const Vec2 b((d11 * d20 - d01 * d21) / den, (d00 * d21 - d01 * d20) / den);
  return isFinite(Vec3(b, 0.f)) ? b : Vec2(1.f / 3.f);
}

// The tangent frame: the file's tangents interpolated (with the first vertex's sign: a triangle's
// vertices share it unless the file mirrors uvs inside one triangle), else the triangle's own from its
// uvs; zero when there is none (degenerate uvs, no uvs, spheres).
inline Vec3 hitShadingNormal(const TraceContext& ctx, const Hit& hit, Counters& counters) {
  if (!ctx.materials.hasNormalMap(hit.material)) return hit.ns;
  Vec4 tangent(0.f);
  const ShapeDesc& s = ctx.scene.shapes[std::size_t(hit.shape)];
  const TriangleMesh& m = s.mesh;
  if (s.type == ShapeType::Mesh && m.hasUvs() && hit.prim >= 0) {
    const std::uint32_t* i = &m.indices[3 * std::size_t(hit.prim)];
    if (m.hasTangents()) {
      const Vec2 bary = meshBarycentrics(m, hit.prim, hit.p);
      const float b1 = bary.x, b2 = bary.y, b0 = 1.f - b1 - b2;
      tangent = Vec4(b0 * Vec3(m.tangents[i[0]]) + b1 * Vec3(m.tangents[i[1]]) + b2 * Vec3(m.tangents[i[2]]),
                     m.tangents[i[0]].w);
    } else {
      tangent = triangleTangent(m.positions[i[0]], m.positions[i[1]], m.positions[i[2]], m.uvs[i[0]], m.uvs[i[1]],
                                m.uvs[i[2]], hit.ns);
    }
  }
  return ctx.materials.mappedNormal(hit.material, hit.uv, UvDerivatives{}, hit.ns, hit.ng, tangent, counters);
}

// The vertex colour (glTF COLOR_0) at a hit, 1 for meshes without.
inline Color hitColor(const TraceContext& ctx, const Hit& hit) {
  const TriangleMesh& m = ctx.scene.shapes[std::size_t(hit.shape)].mesh;
  if (!m.hasColors() || hit.prim < 0) return Color(1.f);
  const std::uint32_t* i = &m.indices[3 * std::size_t(hit.prim)];
  const Vec2 bary = meshBarycentrics(m, hit.prim, hit.p);
  const float b1 = bary.x, b2 = bary.y;
  return (1.f - b1 - b2) * m.colors[i[0]] + b1 * m.colors[i[1]] + b2 * m.colors[i[2]];
}

// The emissive texture's texel (times 1 where there is none) at point p of emitter triangle `prim` of
// `shape` (a light sample's point; hits carry their uv).
inline Color emissionTexel(const TraceContext& ctx, int shape, int prim, const Vec3& p, Counters& counters) {
  if (shape < 0) return Color(1.f);
  const ShapeDesc& s = ctx.scene.shapes[std::size_t(shape)];
  const Texture* t = ctx.materials.emissionTexture(s.material);
  if (!t || s.type != ShapeType::Mesh || !s.mesh.hasUvs() || prim < 0) return Color(1.f);
  const TriangleMesh& m = s.mesh;
  const std::size_t k = 3 * std::size_t(prim);
  const Vec2 bary = meshBarycentrics(m, prim, p);
  const Vec2 uv = (1.f - bary.x - bary.y) * m.uvs[m.indices[k]] + bary.x * m.uvs[m.indices[k + 1]] +
                  bary.y * m.uvs[m.indices[k + 2]];
  counters.add(Counters::texture_samples);
  return t->evaluate(uv, UvDerivatives{});
}

// Emitted radiance of a hit towards w (front side only, CONTRACT §2), with its emissive texture.
inline Color hitEmission(const TraceContext& ctx, const Hit& hit, const Vec3& w, Counters& counters) {
  Color Le = ctx.lights.emitted(hit.shape, hit.prim, hit.p, w);
  if ((Le.x != 0.f || Le.y != 0.f || Le.z != 0.f) && ctx.materials.hasEmissionTexture(hit.material)) {
    counters.add(Counters::texture_samples);
    Le *= ctx.materials.emissionTexture(hit.material)->evaluate(hit.uv, UvDerivatives{});
  }
  return Le;
}

// What the scene's surfaces need beyond a constant BSDF (normal maps, vertex colours, emissive
// textures), decided once per job: an opaque, plain scene pays one predictable branch per use.
struct SurfaceExtras {
  bool normalMaps = false, vertexColors = false, emissionTextures = false;
  bool any() const { return normalMaps || vertexColors || emissionTextures; }
  explicit SurfaceExtras(const TraceContext& ctx) {
    for (std::size_t m = 0; m < ctx.materials.size(); ++m) {
      normalMaps = normalMaps || ctx.materials.hasNormalMap(int(m));
      emissionTextures = emissionTextures || ctx.materials.hasEmissionTexture(int(m));
    }
    for (const ShapeDesc& s : ctx.scene.shapes) vertexColors = vertexColors || s.mesh.hasColors();
  }
  Vec3 normal(const TraceContext& ctx, const Hit& hit, Counters& counters) const {
    return normalMaps ? hitShadingNormal(ctx, hit, counters) : hit.ns;
  }
  Bsdf bsdf(const TraceContext& ctx, const Hit& hit, Counters& counters) const {
    return vertexColors ? ctx.materials.bsdf(hit.material, hit.uv, UvDerivatives{}, counters, hitColor(ctx, hit))
                        : ctx.materials.bsdf(hit.material, hit.uv, UvDerivatives{}, counters);
  }
  Color emitted(const TraceContext& ctx, const Hit& hit, const Vec3& w, Counters& counters) const {
    return emissionTextures ? hitEmission(ctx, hit, w, counters) : ctx.lights.emitted(hit.shape, hit.prim, hit.p, w);
  }
  // The emissive texel at a light sample's point (1 without emissive textures).
  Color lightTexel(const TraceContext& ctx, const LightSample& ls, Counters& counters) const {
    return emissionTextures && ls.shape >= 0 ? emissionTexel(ctx, ls.shape, ls.prim, ls.pLight, counters) : Color(1.f);
  }
};

inline float powerHeuristic(float a, float b) {
  const float a2 = a * a, b2 = b * b;
  if (std::isinf(a2)) return 1.f;
  return a2 + b2 > 0.f ? a2 / (a2 + b2) : 0.f;
}

}  // namespace lucent
