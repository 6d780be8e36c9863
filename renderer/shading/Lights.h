#pragma once
// Every light of a scene in one sampler: point, spot, directional, environment, and area lights (emissive
// triangles sampled by area, emissive spheres by their visible cone from outside / by area from inside),
// with the solid-angle conversion pdf_w = pdf_A r^2 / |cos theta_l|. Light selection by power (CDF over
// lights); inside an emissive mesh, triangles are chosen by area, so the area density is uniform over the
// mesh. Zero-area triangles and zero-radius spheres are never sampled (pdf 0), so nothing can be NaN.
//
// Area emission is one-sided unless the material says "two_sided" (CONTRACT §2, as pbrt-v4's diffuse
// area light): it leaves the side of the counter-clockwise normal of a triangle, the outside of a sphere.
// A sample on a point that faces away from p carries nothing (sample() returns no sample), but the
// densities are those of the sampling itself, facing or not, so the MIS weights of BSDF hits on the front
// (pdfArea) stay exactly the density with which light sampling produces that direction.
#include <cmath>
#include <cstdint>
#include <optional>
#include <vector>

#include "renderer/core/Math.h"
#include "renderer/scene/SceneDesc.h"

namespace lucent {

// KHR_lights_punctual's angular attenuation of a spot light, by the cosine of the angle between its axis
// and the direction to the lit point: 1 within the inner cone, 0 outside the outer cone, and between
// them t^2 with t = (cos theta - cos outer) / (cos inner - cos outer) (the extension's
// "lightAngleScale / lightAngleOffset" form, saturated and squared). Equal cones give a hard edge.
inline float spotFalloff(float cosTheta, float cosInner, float cosOuter) {
  if (!(cosTheta > cosOuter)) return 0.f;
  if (cosTheta >= cosInner) return 1.f;
  const float t = (cosTheta - cosOuter) / (cosInner - cosOuter);
  return t * t;
}

// A spot light's cones by their cosines, computed once per job (every mode keeps one of these).
struct SpotCones {
  float cosInner = 1.f, cosOuter = 0.f;
  explicit SpotCones(const LightDesc& l) : cosInner(std::cos(l.inner_angle)), cosOuter(std::cos(l.outer_angle)) {}
  SpotCones() = default;
  float falloff(float cosTheta) const { return spotFalloff(cosTheta, cosInner, cosOuter); }
};

struct LightSample {
  Color Li{0.f};     // radiance (area/env) or the delta light's irradiance term I/r^2 (point; spot times
                     // its falloff) / E (dir)
  Vec3 wi{0.f};      // unit direction from the shading point towards the light
  float dist = kInfinity;  // distance to the sampled point (infinity for directional/environment)
  float pdf = 0.f;   // solid-angle density including the light-selection probability (1 for delta, times selection)
  bool delta = false;  // point/spot/directional: no MIS (no BSDF sample can hit them)
  bool castsShadows = true;
  int light = -1;    // index into LightSet's lights
  // Area lights: the sampled point and its geometric normal (faces p's side); shape/prim of the emitter.
  Vec3 pLight{0.f};
  Vec3 nLight{0.f};
  int shape = -1;
  int prim = -1;
};

class LightSet {
public:
  enum class Kind { Point, Directional, Environment, Triangles, Sphere, Spot };

  explicit LightSet(const SceneDesc& scene);

  bool empty() const;
  // u0 selects a light, u samples a point on it, as seen from p. The environment is sampled uniformly
  // over the sphere.
  std::optional<LightSample> sample(const Vec3& p, float u0, const Vec2& u) const;
  // The same, with the shading normal n on the side being shaded (zero = unknown): the environment is
  // then sampled cosine-weighted about n (nothing below the surface). pdfEnvironment must then be given
  // the same n.
  std::optional<LightSample> sample(const Vec3& p, const Vec3& n, float u0, const Vec2& u) const {
    if (lights_.empty()) return std::nullopt;
    const int i = selectLight(std::clamp(u0, 0.f, kOneMinusEpsilon));
    // A mesh light picks its triangle from u.x (sampleTriangles), straight from here.
    const Entry& e = lights_[i];
    return e.kind == Kind::Triangles ? sampleTriangles(e, i, p, u) : sampleLight(e, i, p, n, u);
  }

  // Delta lights (point, spot, directional) one by one, for the Whitted tracer, which sums them all at
  // every hit: the incidence at p of light `light` (kind() Point, Spot or Directional). pdf is its
  // selection probability, which the caller does not divide by. No sample where it sends nothing to p
  // (outside a spot's cone, p at the light).
  std::optional<LightSample> sampleDelta(std::size_t light, const Vec3& p) const;
  bool isDelta(std::size_t light) const {
    const Kind k = lights_[light].kind;
    return k == Kind::Point || k == Kind::Spot || k == Kind::Directional;
  }

  // For MIS when a BSDF-sampled ray hits an emitter: the density sample() would have produced for that
  // direction (solid angle, including selection). shape/prim identify the emitter hit; pHit its point,
  // nHit its geometric normal (either orientation). 0 for shapes that are not lights.
  float pdfArea(int shape, int prim, const Vec3& p, const Vec3& pHit, const Vec3& nHit) const;
  float pdfEnvironment(const Vec3& p, const Vec3& dir) const;
  float pdfEnvironment(const Vec3& p, const Vec3& n, const Vec3& dir) const;

  // Radiance of rays that escape the scene (constant environment; black if none).
  Color environment(const Vec3& dir) const;
  // Emitters hit by rays: whether a shape is an area light (emissive material, positive area), and the
  // material's emitted radiance.
  bool isEmissive(int shape) const;
  Color emission(int shape) const;
  // The radiance that leaves point pHit of the shape (triangle prim of a mesh) towards w (pointing away
  // from the surface, any length): the material's emission on the front side or for a two-sided
  // material, zero on the back of a one-sided one. Zero for shapes that do not emit.
  // Inline for the shapes that emit nothing (most hits), out of line for the emitters.
  Color emitted(int shape, int prim, const Vec3& pHit, const Vec3& w) const {
    // (A negative shape is out of range as a size_t too.)
    if (std::size_t(shape) >= shapeSides_.size() || shapeSides_[std::size_t(shape)] == kNoEmission) return Color(0.f);
    return emitterEmitted(shape, prim, pHit, w);
  }

  bool hasEnvironment() const;
  bool hasAreaLights() const;
  bool hasDeltaLights() const;
  std::size_t count() const;
  Kind kind(std::size_t light) const { return lights_[light].kind; }
  float selectionProbability(std::size_t light) const { return lights_[light].pSelect; }

private:
  struct Entry {
    Kind kind = Kind::Point;
    Vec3 position{0.f};    // point / sphere centre
    Vec3 direction{0.f};   // directional: direction light travels; spot: its axis
    SpotCones cones;       // spot
    Color value{0.f};      // intensity / irradiance / radiance / emitted radiance
    float radius = 0.f;    // sphere
    bool shadows = true;
    bool twoSided = false; // area lights: emits from both sides
    int shape = -1;
    float power = 0.f;     // luminance power, for selection
    float pSelect = 0.f;
    // Triangles: index range into the triangle tables, and the mesh's total area.
    std::size_t triBegin = 0, triEnd = 0;
    double area = 0.0;
    double pdfPerArea = 0.0;  // pSelect / area: the area density of a point of this light, selection included
  };
  struct Tri {
    Vec3 p0, e1, e2;  // p0, p1 - p0, p2 - p0
    Vec3 n;           // unit winding normal, normalize(e1 x e2)
    int prim;
  };
  int selectLight(float u0) const {
    if (lights_.size() == 1) return 0;  // nothing to select (searchLight would return 0 too)
    return searchLight(u0);
  }
  int searchLight(float u0) const;
  Color emitterEmitted(int shape, int prim, const Vec3& pHit, const Vec3& w) const;
  std::optional<LightSample> sampleLight(const Entry& e, int index, const Vec3& p, const Vec3& n,
                                         const Vec2& u) const;
  std::optional<LightSample> sampleTriangles(const Entry& e, int index, const Vec3& p, const Vec2& u) const;
  float envPdf(const Vec3& n, const Vec3& dir) const;

  std::vector<Entry> lights_;
  std::vector<float> lightCdf_;       // size count()+1, cdf over lights by power
  std::vector<Tri> tris_;             // every emissive triangle of positive area
  std::vector<float> triCdf_;         // per-mesh cumulative area (within [triBegin, triEnd))
  std::vector<int> shapeLight_;       // shape -> light index or -1
  std::vector<Color> shapeEmission_;  // shape -> emitted radiance (material emission)
  // shape -> 0 one-sided, 1 two-sided, 2 one-sided sphere (front = away from shapeCenter_), kNoEmission
  // for a shape whose material emits nothing
  static constexpr std::uint8_t kNoEmission = 3;
  std::vector<std::uint8_t> shapeSides_;
  std::vector<Vec3> shapeCenter_;     // spheres: centre
  std::vector<std::vector<int>> primTri_;  // per emissive mesh shape: prim -> tris_ index or -1
  int environment_ = -1;              // light index of the environment, -1 if none (or black)
  Color envRadiance_{0.f};
  bool hasArea_ = false, hasDelta_ = false;
};

}  // namespace lucent
