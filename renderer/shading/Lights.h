#pragma once
// Every light of a scene in one sampler: point, directional, environment, and area lights (emissive
// triangles sampled by area, emissive spheres by their visible cone from outside / by area from inside),
// with the solid-angle conversion pdf_w = pdf_A r^2 / |cos theta_l|. Light selection by power.
#include <cstdint>
#include <optional>
#include <vector>

#include "renderer/core/Math.h"
#include "renderer/scene/SceneDesc.h"

namespace lucent {

struct LightSample {
  Color Li{0.f};     // radiance (area/env) or the delta light's irradiance term I/r^2 (point) / E (dir)
  Vec3 wi{0.f};      // unit direction from the shading point towards the light
  float dist = kInfinity;  // distance to the sampled point (infinity for directional/environment)
  float pdf = 0.f;   // solid-angle density including the light-selection probability (1 for delta, times selection)
  bool delta = false;  // point/directional: no MIS
  bool castsShadows = true;
  int light = -1;
};

class LightSet {
public:
  explicit LightSet(const SceneDesc& scene);

  bool empty() const;
  // u0 selects a light, u samples a point on it, as seen from p (with surface normal n, may be zero).
  std::optional<LightSample> sample(const Vec3& p, float u0, const Vec2& u) const;

  // For MIS when a BSDF-sampled ray hits an emitter: the density sample() would have produced for that
  // direction (solid angle, including selection). shape/prim identify the emitter hit; pHit its point.
  float pdfArea(int shape, int prim, const Vec3& p, const Vec3& pHit, const Vec3& nHit) const;
  float pdfEnvironment(const Vec3& p, const Vec3& dir) const;

  // Radiance of rays that escape the scene (constant environment; black if none).
  Color environment(const Vec3& dir) const;
  bool hasEnvironment() const;
  bool hasAreaLights() const;
  bool hasDeltaLights() const;
  std::size_t count() const;

private:
  struct Entry;  // defined in Lights.cpp
  std::vector<Entry*> dummy_;  // replaced by the implementation (see Lights.cpp)
};

}  // namespace lucent
