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
template <typename Kernel>
void renderTile(const Kernel& kernel, const TraceContext& ctx, const Tile& tile, std::uint64_t first,
                std::uint32_t count, Film& film, Counters& counters, int filmX0 = 0, int filmY0 = 0) {
  const RenderSettings& rs = ctx.scene.render;
  Sampler sampler(rs.sampler, rs.seed);
  const bool jitter = ctx.plan.has(Effect::Antialiasing);
  const bool clamp = rs.clamp.has_value();
  const float clampValue = clamp ? *rs.clamp : kInfinity;
  for (int y = tile.y0; y < tile.y1; ++y) {
    for (int x = tile.x0; x < tile.x1; ++x) {
      sampler.startPixel(x, y);
      for (std::uint32_t s = 0; s < count; ++s) {
        sampler.startSample(first + s);
        // The pixel jitter is always drawn so that later dimensions do not shift with the plan.
        const Vec2 j = sampler.get2D();
        const Vec2 offset = jitter ? j : Vec2(0.5f);
        const Ray ray = ctx.camera.generateRay(static_cast<float>(x) + offset.x, static_cast<float>(y) + offset.y);
        counters.add(Counters::camera_rays);
        counters.add(Counters::samples);
        Color L = kernel.Li(ray, sampler, counters);
        if (!isFinite(L)) {
          counters.add(Counters::nan_samples);
          continue;
        }
        if (clamp) {
          const float m = maxComponent(L);
          if (m > clampValue) L *= clampValue / m;
        }
        film.addSample(x - filmX0, y - filmY0, L, first + s);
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
  const bool opaque = bsdf.type() != MaterialType::Dielectric;
  if (opaque && glm::dot(wo, ng) < 0.f) {
    ng = -ng;
    ns = -ns;
  }
  if (opaque && glm::dot(wo, ns) <= 0.f) ns = ng;
  return {ng, ns, Frame::fromNormal(ns), opaque};
}

inline float powerHeuristic(float a, float b) {
  const float a2 = a * a, b2 = b * b;
  if (std::isinf(a2)) return 1.f;
  return a2 + b2 > 0.f ? a2 / (a2 + b2) : 0.f;
}

}  // namespace lucent
