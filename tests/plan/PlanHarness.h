#pragma once
// Renders one scene under --plan auto and --plan full and compares the two: bitwise for deterministic
// kernels (same seed, the samplers draw the same dimensions under both plans), by a per-pixel z-test
// otherwise.
#include <algorithm>
#include <cmath>
#include <memory>
#include <string>

#include "renderer/render/Render.h"
#include "tests/trace/SceneBuilders.h"

namespace lucent::test {

struct Run {
  Film film;
  Counters counters;
  Plan plan;
  RenderMode mode = RenderMode::Path;
};

inline Run renderWith(SceneDesc s, PlanMode pm) {
  s.render.plan = pm;
  s.render.seconds.reset();
  s.render.target_error.reset();
  RenderSession session(std::make_shared<const SceneDesc>(std::move(s)));
  session.film().keepSampleVariance();  // zTest reads the sums of squares
  const RenderReport r = render(session, {}, StopToken{});
  return {session.film(), r.counters, r.plan, r.mode};
}

inline bool skippedWithReason(const Plan& p, Effect e) {
  return !p.has(e) && std::any_of(p.skipped.begin(), p.skipped.end(),
                                  [&](const Plan::Skip& s) { return s.effect == e && !s.reason.empty(); });
}

// Number of pixels whose means differ (exact comparison of the float images).
inline std::size_t differingPixels(const Film& a, const Film& b) {
  const Image ia = a.resolve(), ib = b.resolve();
  std::size_t n = 0;
  for (std::size_t i = 0; i < ia.pixelCount(); ++i)
    if (ia.rgb[3 * i] != ib.rgb[3 * i] || ia.rgb[3 * i + 1] != ib.rgb[3 * i + 1] || ia.rgb[3 * i + 2] != ib.rgb[3 * i + 2])
      ++n;
  return n;
}

inline double maxAbsDiff(const Film& a, const Film& b) {
  const Image ia = a.resolve(), ib = b.resolve();
  double m = 0;
  for (std::size_t i = 0; i < ia.rgb.size(); ++i) m = std::max(m, double(std::abs(ia.rgb[i] - ib.rgb[i])));
  return m;
}

inline double meanValue(const Film& f) {
  const Image im = f.resolve();
  double s = 0;
  for (float v : im.rgb) s += v;
  return s / double(im.rgb.size());
}

// Per-pixel, per-channel two-sample z-test of independent renders (different seeds): the fraction of
// channels with |z| > 4 (expected ~6e-5 under the null hypothesis, heavier tails allowed for) and the
// number of channels whose zero variance on both sides hides a different mean.
struct ZTest {
  double outlierFraction = 0;
  std::size_t exactMismatches = 0;
  double meanZ2 = 0;  // ~1 when both renders estimate the same image with honest variances
};

inline ZTest zTest(const Film& a, const Film& b) {
  ZTest t;
  std::size_t channels = 0, outliers = 0, tested = 0;
  double z2 = 0;
  for (int y = 0; y < a.height(); ++y)
    for (int x = 0; x < a.width(); ++x) {
      const Film::Pixel &pa = a.pixel(x, y), &pb = b.pixel(x, y);
      for (int c = 0; c < 3; ++c) {
        ++channels;
        const double na = double(pa.n), nb = double(pb.n);
        const double ma = pa.sum[c] / na, mb = pb.sum[c] / nb;
        const double va = std::max(0.0, pa.sumSq[c] / na - ma * ma) / std::max(1.0, na - 1.0);
        const double vb = std::max(0.0, pb.sumSq[c] / nb - mb * mb) / std::max(1.0, nb - 1.0);
        const double v = va + vb;
        if (!(v > 1e-12 * std::max(1.0, ma * ma))) {
          if (std::abs(ma - mb) > 1e-5 * std::max(1.0, std::abs(ma))) ++t.exactMismatches;
          continue;
        }
        const double z = (ma - mb) / std::sqrt(v);
        z2 += z * z;
        ++tested;
        if (std::abs(z) > 4.0) ++outliers;
      }
    }
  t.outlierFraction = channels ? double(outliers) / double(channels) : 0.0;
  t.meanZ2 = tested ? z2 / double(tested) : 0.0;
  return t;
}

inline LightDesc pointLight(Vec3 p, Color I, bool shadows = true, float radius = 0.f) {
  LightDesc l;
  l.type = LightType::Point;
  l.position = p;
  l.intensity = I;
  l.shadows = shadows;
  l.radius = radius;
  return l;
}

inline LightDesc environmentLight(Color L) {
  LightDesc l;
  l.type = LightType::Environment;
  l.radiance = L;
  return l;
}

inline MaterialDesc dielectric(float ior = 1.5f) {
  MaterialDesc m;
  m.type = MaterialType::Dielectric;
  m.ior = ior;
  return m;
}

inline MaterialDesc microfacet(Color albedo, float roughness, float metallic = 0.f) {
  MaterialDesc m;
  m.type = MaterialType::Microfacet;
  m.albedo.value = albedo;
  m.roughness = roughness;
  m.metallic = metallic;
  return m;
}

inline MaterialDesc phong(Color kd, Color ks, float shininess = 32.f) {
  MaterialDesc m;
  m.type = MaterialType::Phong;
  m.kd.value = kd;
  m.ks = ks;
  m.shininess = shininess;
  return m;
}

inline MaterialDesc checkerDiffuse() {
  MaterialDesc m;
  m.type = MaterialType::Diffuse;
  m.albedo.kind = ColorDesc::Kind::Checker;
  m.albedo.checker_scale = 8.f;
  m.albedo.checker_a = Color(0.1f);
  m.albedo.checker_b = Color(0.8f);
  return m;
}

// A small, plan-sensitive stage: a camera looking down at the origin from (0, 2, 4), film w x h.
inline SceneDesc stage(int w = 48, int h = 36, int spp = 4, RenderMode mode = RenderMode::Path, int maxDepth = 4) {
  SceneDesc s;
  s.film = {w, h};
  s.camera.position = {0, 2, 4};
  s.camera.look_at = {0, 0.5f, 0};
  s.camera.fov_y = 45.f;
  s.render.mode = mode;
  s.render.spp = spp;
  s.render.max_depth = maxDepth;
  s.render.seed = 7;
  s.render.threads = 2;
  return s;
}

// A floor made of an n x n grid of quads (one planar mesh, rotated so that it is axis-aligned with
// nothing), centred at the origin.
inline void addTiltedGrid(SceneDesc& s, int n, float size, int material) {
  ShapeDesc sh;
  sh.type = ShapeType::Mesh;
  const Vec3 N = glm::normalize(Vec3(0.02f, 1.f, 0.1f));
  const Vec3 u = glm::normalize(glm::cross(Vec3(0.f, 0.f, 1.f), N));
  const Vec3 w = glm::cross(N, u);  // triangles (a, b, d) face +N
  for (int j = 0; j <= n; ++j)
    for (int i = 0; i <= n; ++i) {
      const float a = (float(i) / float(n) - 0.5f) * size, b = (float(j) / float(n) - 0.5f) * size;
      sh.mesh.positions.push_back(a * u + b * w);
    }
  for (int j = 0; j < n; ++j)
    for (int i = 0; i < n; ++i) {
      const std::uint32_t a = std::uint32_t(j * (n + 1) + i), b = a + 1, c = a + std::uint32_t(n + 1), d = c + 1;
      sh.mesh.indices.insert(sh.mesh.indices.end(), {a, b, d, a, d, c});
    }
  sh.material = material;
  sh.pointer = "/shapes/" + std::to_string(s.shapes.size());
  s.shapes.push_back(std::move(sh));
}

}  // namespace lucent::test
