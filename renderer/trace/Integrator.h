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
// depends only on the pixel; the sample is dropped (and counted) if it is not finite.
//
// A kernel that can start from a given first hit (LiFromHit) gets its camera rays traced in packets of
// TraceScene::kPacketSize: the (pixel, sample) pairs are taken in the same order as one at a time (a
// pixel's samples in index order, then the next pixel), so the film sees the same sequence of samples,
// and a lane's hit does not depend on its neighbours, so the image does not depend on the grouping.
template <typename Kernel>
void renderTile(const Kernel& kernel, const TraceContext& ctx, const Tile& tile, std::uint64_t first,
                std::uint32_t count, Film& film, Counters& counters) {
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
    film.addSample(x, y, L, index);
  };
  // The camera ray of the current sample. The pixel jitter is always drawn so that later dimensions do
  // not shift with the plan.
  const auto cameraRay = [&](int x, int y) {
    const Vec2 j = sampler.get2D();
    const Vec2 offset = jitter ? j : Vec2(0.5f);
    counters.add(Counters::camera_rays);
    counters.add(Counters::samples);
    return ctx.camera.generateRay(static_cast<float>(x) + offset.x, static_cast<float>(y) + offset.y);
  };
  if constexpr (requires(const Ray& r, const std::optional<Hit>& h) { kernel.LiFromHit(r, h, sampler, counters); }) {
    constexpr int kN = TraceScene::kPacketSize;
    struct Lane {
      int x, y;
      std::uint64_t index;
      Sampler sampler;
    };
    Lane lanes[kN];
    Ray rays[kN];
    std::optional<Hit> hits[kN];
    int n = 0;
    const auto flush = [&] {
      ctx.geometry.intersectPacket(rays, n, hits);
      for (int i = 0; i < n; ++i)
        addSample(lanes[i].x, lanes[i].y, kernel.LiFromHit(rays[i], hits[i], lanes[i].sampler, counters),
                  lanes[i].index);
      n = 0;
    };
    for (int y = tile.y0; y < tile.y1; ++y) {
      for (int x = tile.x0; x < tile.x1; ++x) {
        sampler.startPixel(x, y);
        for (std::uint32_t s = 0; s < count; ++s) {
          sampler.startSample(first + s);
          rays[n] = cameraRay(x, y);
          lanes[n] = {x, y, first + s, sampler};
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
