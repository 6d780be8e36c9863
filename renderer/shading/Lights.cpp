#include "renderer/shading/Lights.h"

#include <cmath>

#include "renderer/core/Error.h"
#include "renderer/geometry/Degenerate.h"
#include "renderer/geometry/Frame.h"
#include "renderer/shading/Bsdf.h"

namespace lucent {

namespace {

// sin^2(1.5 deg): below it 1 - cos(theta_max) loses all precision in float; pbrt-v4 switches to the
// Taylor expansion sin^2 / 2 there. sample() and pdfArea() both go through this one function.
constexpr float kSmallCone = 0.00068523f;

struct Cone {
  float sin2Max, cosMax, oneMinusCosMax;
};

inline Cone sphereCone(float dist2ToCenter, float radius) {
  Cone c;
  c.sin2Max = radius * radius / dist2ToCenter;
  c.cosMax = safeSqrt(1.f - c.sin2Max);
  c.oneMinusCosMax = c.sin2Max < kSmallCone ? 0.5f * c.sin2Max : 1.f - c.cosMax;
  return c;
}

inline bool insideSphere(const Vec3& p, const Vec3& c, float r) {
  const Vec3 d = p - c;
  return glm::dot(d, d) <= r * r;
}

}  // namespace

LightSet::LightSet(const SceneDesc& scene) {
  // Scene bounds: the power of infinite lights is their flux through the scene's bounding disk.
  Vec3 lo(kInfinity), hi(-kInfinity);
  for (const ShapeDesc& s : scene.shapes) {
    if (s.type == ShapeType::Sphere) {
      lo = glm::min(lo, s.center - Vec3(s.radius));
      hi = glm::max(hi, s.center + Vec3(s.radius));
    }
    for (const Vec3& p : s.mesh.positions) lo = glm::min(lo, p), hi = glm::max(hi, p);
  }
  for (const LightDesc& l : scene.lights)
    if (l.type == LightType::Point || l.type == LightType::Spot)
      lo = glm::min(lo, l.position), hi = glm::max(hi, l.position);
  // Relative: a scene modelled in millimetres has a radius of 1e-3 and its lights the same weights.
  const float extent = lo.x <= hi.x ? 0.5f * glm::length(hi - lo) : 0.f;
  const float sceneRadius = extent > 0.f && std::isfinite(extent) ? extent : 1.f;
  const float diskArea = kPi * sceneRadius * sceneRadius;

  for (const LightDesc& l : scene.lights) {
    Entry e;
    e.shadows = l.shadows;
    switch (l.type) {
      case LightType::Point:
        e.kind = Kind::Point;
        e.position = l.position;
        e.value = l.intensity;
        e.power = 4.f * kPi * luminance(l.intensity);
        break;
      case LightType::Spot: {
        e.kind = Kind::Spot;
        e.cones = SpotCones(l);
        e.position = l.position;
        e.direction = glm::normalize(l.direction);
        e.value = l.intensity;
        // Selection power: the flux through the cones, the falloff band counted half (pbrt-v4
        // SpotLight::Phi's approximation).
        const SpotCones& c = e.cones;
        e.power = 2.f * kPi * ((1.f - c.cosInner) + 0.5f * (c.cosInner - c.cosOuter)) * luminance(l.intensity);
        break;
      }
      case LightType::Directional:
        e.kind = Kind::Directional;
        e.direction = glm::normalize(l.direction);
        e.value = l.irradiance;
        e.power = diskArea * luminance(l.irradiance);
        break;
      case LightType::Environment:
        e.kind = Kind::Environment;
        e.value = l.radiance;
        envRadiance_ += l.radiance;
        e.power = 4.f * kPi * diskArea * luminance(l.radiance);
        break;
    }
    if (!(e.power > 0.f) || !std::isfinite(e.power)) continue;  // black lights add nothing
    if (e.kind == Kind::Environment) {
      if (environment_ >= 0) {  // several environments: one constant of their sum
        lights_[environment_].value += e.value;
        lights_[environment_].power += e.power;
        continue;
      }
      environment_ = int(lights_.size());
    }
    lights_.push_back(e);
  }

  shapeLight_.assign(scene.shapes.size(), -1);
  shapeEmission_.assign(scene.shapes.size(), Color(0.f));
  shapeSides_.assign(scene.shapes.size(), kNoEmission);
  shapeCenter_.assign(scene.shapes.size(), Vec3(0.f));
  primTri_.resize(scene.shapes.size());
  for (std::size_t si = 0; si < scene.shapes.size(); ++si) {
    const ShapeDesc& s = scene.shapes[si];
    if (s.material < 0 || std::size_t(s.material) >= scene.materials.size()) continue;
    const MaterialDesc& m = scene.materials[s.material];
    // Written `!= 0` so that a NaN emission reaches the samples (where it is dropped and counted).
    if (m.emission.x != 0.f || m.emission.y != 0.f || m.emission.z != 0.f) {
      shapeEmission_[si] = m.emission;
      shapeSides_[si] = m.two_sided ? 1 : s.type == ShapeType::Sphere ? 2 : 0;
      shapeCenter_[si] = s.center;
    }
    if (!m.isEmissive()) continue;
    Entry e;
    e.shape = int(si);
    e.value = m.emission;
    e.twoSided = m.two_sided;
    // Selection power: the flux pi * A * Le leaving each emitting side (pbrt-v4 DiffuseAreaLight::Phi).
    const double flux = (m.two_sided ? 2.0 : 1.0) * kPi * double(luminance(m.emission));
    if (s.type == ShapeType::Sphere) {
      if (isDegenerateSphere(s.center, s.radius)) continue;  // dropped by every mode (geometry/Degenerate.h)
      e.kind = Kind::Sphere;
      e.position = s.center;
      e.radius = s.radius;
      e.area = 4.0 * kPi * double(s.radius) * s.radius;
      e.power = float(flux * e.area);
    } else {
      e.kind = Kind::Triangles;
      e.triBegin = tris_.size();
      const TriangleMesh& mesh = s.mesh;
      std::vector<int>& map = primTri_[si];
      map.assign(mesh.triangleCount(), -1);
      double area = 0.0;
      for (std::size_t t = 0; t < mesh.triangleCount(); ++t) {
        // A triangle every mode drops (geometry/Degenerate.h: bad index, unusable vertex, no normal)
        // cannot be hit, so it is no part of the light either: sampling it would bias the estimator.
        if (isDegenerateTriangle(mesh, t)) continue;
        const std::uint32_t i0 = mesh.indices[3 * t], i1 = mesh.indices[3 * t + 1], i2 = mesh.indices[3 * t + 2];
        Tri tri{mesh.positions[i0], mesh.positions[i1] - mesh.positions[i0], mesh.positions[i2] - mesh.positions[i0],
                Vec3(0.f), int(t)};
        const Vec3 c = glm::cross(tri.e1, tri.e2);
        tri.n = glm::normalize(c);
        const float a = 0.5f * glm::length(c);
        if (!(a > 0.f) || !std::isfinite(a)) continue;  // a float area that underflows: nothing to sample
        area += a;
        map[t] = int(tris_.size());
        tris_.push_back(tri);
        triCdf_.push_back(float(area));
      }
      e.triEnd = tris_.size();
      if (e.triEnd == e.triBegin) continue;
      for (std::size_t t = e.triBegin; t < e.triEnd; ++t) triCdf_[t] = float(triCdf_[t] / area);
      triCdf_[e.triEnd - 1] = 1.f;
      e.area = area;
      e.power = float(flux * area);
    }
    if (!(e.power > 0.f) || !std::isfinite(e.power)) continue;
    shapeLight_[si] = int(lights_.size());
    lights_.push_back(e);
    hasArea_ = true;
  }
  double total = 0.0;
  for (const Entry& e : lights_) total += e.power;
  // Selection: half by power, half uniform over lights. Pure power selection starves a light whose
  // "power" is small next to an infinite light's flux through the scene's bounding disk (a point
  // light over a large floor lit by the sun was picked 1 in 200 times: fireflies of 1000x the pixel
  // value); the uniform half bounds every light's selection probability from below by 1/(2N).
  const double uniform = lights_.empty() ? 0.0 : 1.0 / double(lights_.size());
  lightCdf_.assign(lights_.size() + 1, 0.f);
  double acc = 0.0;
  for (std::size_t i = 0; i < lights_.size(); ++i) {
    acc += 0.5 * lights_[i].power / total + 0.5 * uniform;
    lightCdf_[i + 1] = float(acc);
    if (isDelta(i)) hasDelta_ = true;
  }
  if (!lights_.empty()) lightCdf_.back() = 1.f;
  // The probability actually realised by selectLight() (the float cdf's steps), so that every pdf
  // reported includes exactly the selection that happened.
  for (Entry& e : lights_) {
    e.pSelect = lightCdf_[&e - lights_.data() + 1] - lightCdf_[&e - lights_.data()];
    if (e.area > 0.0) e.pdfPerArea = double(e.pSelect) / e.area;
  }
}

bool LightSet::empty() const { return lights_.empty(); }
bool LightSet::hasEnvironment() const { return environment_ >= 0; }
bool LightSet::hasAreaLights() const { return hasArea_; }
bool LightSet::hasDeltaLights() const { return hasDelta_; }
std::size_t LightSet::count() const { return lights_.size(); }

Color LightSet::emitterEmitted(int shape, int prim, const Vec3& pHit, const Vec3& w) const {
  const Color& Le = shapeEmission_[shape];
  switch (shapeSides_[shape]) {
    case 1: return Le;
    case 2: return glm::dot(pHit - shapeCenter_[shape], w) > 0.f ? Le : Color(0.f);
    default: break;
  }
  // The triangle's winding normal, as sample() uses it (not the hit's normal, which interpolated normals
  // may turn). A triangle that is no part of the light (a float area of zero) cannot say: it emits.
  const std::vector<int>& map = primTri_[shape];
  if (prim < 0 || std::size_t(prim) >= map.size() || map[prim] < 0) return Le;
  return glm::dot(tris_[map[prim]].n, w) > 0.f ? Le : Color(0.f);
}

bool LightSet::isEmissive(int shape) const {
  return shape >= 0 && std::size_t(shape) < shapeLight_.size() && shapeLight_[shape] >= 0;
}
Color LightSet::emission(int shape) const {
  return shape >= 0 && std::size_t(shape) < shapeEmission_.size() ? shapeEmission_[shape] : Color(0.f);
}
Color LightSet::environment(const Vec3& /*dir*/) const { return envRadiance_; }

int LightSet::searchLight(float u0) const {
  // First i with cdf[i+1] > u0; lights of zero probability are never chosen.
  const auto it = std::upper_bound(lightCdf_.begin() + 1, lightCdf_.end(), u0);
  int i = int(it - lightCdf_.begin()) - 1;
  return std::clamp(i, 0, int(lights_.size()) - 1);
}

std::optional<LightSample> LightSet::sample(const Vec3& p, float u0, const Vec2& u) const {
  return sample(p, Vec3(0.f), u0, u);
}

// Out of sampleLight's switch: the common case of mesh lights gets a function of its own, without the
// register saves and stack frame the sphere and environment cases need.
std::optional<LightSample> LightSet::sampleTriangles(const Entry& e, int index, const Vec3& p, const Vec2& u) const {
  LightSample s;
  s.light = index;
  s.castsShadows = e.shadows;
  // Triangle by area (binary search in this mesh's cdf) on u.x, then a uniform point on it from u.x
  // remapped into that triangle's interval and u.y: the light's 2D sample stays one stratified
  // point set over the whole mesh (a quad's two triangles share the net), which the remainder of the
  // light-selection dimension would not give.
  // The search and the two selections below are branch-free: u is a fresh random pair at every call, so
  // a branch on it is mispredicted half the time (a quad light's two triangles; the triangle's halves),
  // which cost more than the arithmetic of both sides. Same values as std::upper_bound and the branches.
  const float* cdf = triCdf_.data() + e.triBegin;
  std::size_t len = e.triEnd - e.triBegin;
  while (len > 1) {  // the first entry > u.x, as std::upper_bound (the cdf is sorted)
    const std::size_t half = len / 2;
    cdf = cdf[half - 1] <= u.x ? cdf + half : cdf;
    len -= half;
  }
  std::size_t t = std::size_t(cdf - triCdf_.data()) + (*cdf <= u.x ? 1 : 0);
  t = std::min(t, e.triEnd - 1);
  const bool later = t > e.triBegin;
  const float before = triCdf_[t - (later ? 1 : 0)];
  const float lo = later ? before : 0.f, hi = triCdf_[t];
  const Vec2 ut(hi > lo ? std::clamp((u.x - lo) / (hi - lo), 0.f, kOneMinusEpsilon) : 0.f, u.y);
  const Tri& tri = tris_[t];
  // pbrt-v4 SampleUniformTriangle (area-preserving, no sqrt): both halves computed, one kept.
  const bool lower = ut.x < ut.y;
  const float b0a = ut.x / 2.f, b1a = ut.y - b0a, b2a = 1.f - b0a - b1a;
  const float b1b = ut.y / 2.f, b0b = ut.x - b1b, b2b = 1.f - b0b - b1b;
  const float b1 = lower ? b1a : b1b, b2 = lower ? b2a : b2b;
  const Vec3 pl = tri.p0 + b1 * tri.e1 + b2 * tri.e2;
  const Vec3 nl = tri.n;
  const Vec3 d = pl - p;
  const float d2 = glm::dot(d, d);
  if (!(d2 > 0.f)) return std::nullopt;
  s.dist = std::sqrt(d2);
  s.wi = d / s.dist;
  // The back of a one-sided emitter sends nothing towards p (its density is still pdfArea's).
  if (!e.twoSided && !(glm::dot(nl, s.wi) < 0.f)) return std::nullopt;
  const float cosL = std::abs(glm::dot(nl, s.wi));
  if (!(cosL > 1e-7f)) return std::nullopt;  // edge-on: no energy, and the density would blow up
  s.pdf = float(e.pdfPerArea * double(d2) / cosL);
  if (!(s.pdf > 0.f) || !std::isfinite(s.pdf)) return std::nullopt;
  s.Li = e.value;
  s.pLight = pl;
  s.nLight = glm::dot(nl, s.wi) > 0.f ? -nl : nl;  // faces p
  s.shape = e.shape;
  s.prim = tri.prim;
  return s;
}

std::optional<LightSample> LightSet::sampleLight(const Entry& e, int index, const Vec3& p, const Vec3& n,
                                                 const Vec2& u) const {
  LightSample s;
  s.light = index;
  s.castsShadows = e.shadows;
  switch (e.kind) {
    case Kind::Point:
    case Kind::Spot: {
      const Vec3 d = e.position - p;
      const float d2 = glm::dot(d, d);
      if (!(d2 > 0.f) || !std::isfinite(d2)) return std::nullopt;
      s.dist = std::sqrt(d2);
      s.wi = d / s.dist;
      s.Li = e.value / d2;
      if (e.kind == Kind::Spot) {
        const float falloff = e.cones.falloff(-glm::dot(e.direction, s.wi));
        if (!(falloff > 0.f)) return std::nullopt;  // outside the outer cone: no light, no shadow ray
        s.Li *= falloff;
      }
      s.pdf = e.pSelect;
      s.delta = true;
      s.pLight = e.position;
      return s;
    }
    case Kind::Directional:
      s.wi = -e.direction;
      s.Li = e.value;
      s.pdf = e.pSelect;
      s.delta = true;
      return s;
    case Kind::Environment: {
      const bool hasN = glm::dot(n, n) > 0.f;
      if (hasN) {
        const Frame f = Frame::fromNormal(glm::normalize(n));
        const Vec3 local = sampleCosineHemisphere(u);
        if (!(local.z > 0.f)) return std::nullopt;
        s.wi = glm::normalize(f.toWorld(local));
      } else {
        s.wi = sampleUniformSphere(u);
      }
      s.pdf = envPdf(hasN ? glm::normalize(n) : Vec3(0.f), s.wi) * e.pSelect;
      if (!(s.pdf > 0.f)) return std::nullopt;
      s.Li = e.value;
      return s;
    }
    case Kind::Triangles:
      return sampleTriangles(e, index, p, u);
    case Kind::Sphere: {
      const Vec3 toC = e.position - p;
      const float dc2 = glm::dot(toC, toC);
      Vec3 pl, nl;
      if (insideSphere(p, e.position, e.radius)) {
        // Inside, every point of the sphere shows its inner side: only a two-sided sphere lights p.
        if (!e.twoSided) return std::nullopt;
        nl = sampleUniformSphere(u);
        pl = e.position + e.radius * nl;
      } else {
        // pbrt-v4 Sphere::Sample(ctx, u): uniform in the cone of directions subtended by the sphere.
        const float dc = std::sqrt(dc2);
        const float sinMax = e.radius / dc;
        const Cone cone = sphereCone(dc2, e.radius);
        float cosTheta = (cone.cosMax - 1.f) * u.x + 1.f;
        float sin2Theta = 1.f - cosTheta * cosTheta;
        if (cone.sin2Max < kSmallCone) {
          sin2Theta = cone.sin2Max * u.x;
          cosTheta = std::sqrt(1.f - sin2Theta);
        }
        // Angle at the centre between the axis and the sampled point.
        const float cosAlpha = sin2Theta / sinMax + cosTheta * safeSqrt(1.f - sin2Theta / (sinMax * sinMax));
        const float sinAlpha = safeSqrt(1.f - cosAlpha * cosAlpha);
        const float phi = 2.f * kPi * u.y;
        const Frame f = Frame::fromNormal(toC / dc);
        nl = glm::normalize(f.toWorld(-Vec3(sinAlpha * std::cos(phi), sinAlpha * std::sin(phi), cosAlpha)));
        pl = e.position + e.radius * nl;
      }
      const Vec3 d = pl - p;
      const float d2 = glm::dot(d, d);
      if (!(d2 > 0.f)) return std::nullopt;
      s.dist = std::sqrt(d2);
      s.wi = d / s.dist;
      s.pdf = pdfArea(e.shape, 0, p, pl, nl);
      if (!(s.pdf > 0.f) || !std::isfinite(s.pdf)) return std::nullopt;
      s.Li = e.value;
      s.pLight = pl;
      s.nLight = glm::dot(nl, s.wi) > 0.f ? -nl : nl;
      s.shape = e.shape;
      s.prim = 0;
      return s;
    }
  }
  return std::nullopt;
}

std::optional<LightSample> LightSet::sampleDelta(std::size_t light, const Vec3& p) const {
  if (light >= lights_.size() || !isDelta(light)) return std::nullopt;
  return sampleLight(lights_[light], int(light), p, Vec3(0.f), Vec2(0.f));
}

float LightSet::pdfArea(int shape, int prim, const Vec3& p, const Vec3& pHit, const Vec3& nHit) const {
  if (!isEmissive(shape)) return 0.f;
  const Entry& e = lights_[shapeLight_[shape]];
  const Vec3 d = pHit - p;
  const float d2 = glm::dot(d, d);
  if (!(d2 > 0.f)) return 0.f;
  if (e.kind == Kind::Triangles) {
    const std::vector<int>& map = primTri_[shape];
    if (prim < 0 || std::size_t(prim) >= map.size() || map[prim] < 0) return 0.f;
    // The triangle's own normal (not nHit, which may be interpolated): exactly what sample() used.
    const Vec3& nl = tris_[map[prim]].n;
    const float cosL = std::abs(glm::dot(nl, d)) / std::sqrt(d2);
    if (!(cosL > 1e-7f)) return 0.f;
    return float(e.pdfPerArea * double(d2) / cosL);
  }
  // Sphere.
  if (insideSphere(p, e.position, e.radius)) {
    const float nn = glm::dot(nHit, nHit);
    const Vec3 nl = nn > 0.f ? nHit / std::sqrt(nn) : glm::normalize(pHit - e.position);
    const float cosL = std::abs(glm::dot(nl, d)) / std::sqrt(d2);
    if (!(cosL > 1e-7f)) return 0.f;
    return float(double(e.pSelect) / e.area * double(d2) / cosL);
  }
  const Vec3 toC = e.position - p;
  const Cone cone = sphereCone(glm::dot(toC, toC), e.radius);
  if (!(cone.oneMinusCosMax > 0.f)) return 0.f;
  return e.pSelect / (2.f * kPi * cone.oneMinusCosMax);
}

float LightSet::envPdf(const Vec3& n, const Vec3& dir) const {
  if (glm::dot(n, n) > 0.f) return std::max(0.f, glm::dot(n, glm::normalize(dir))) * kInvPi;
  return kInv4Pi;
}

float LightSet::pdfEnvironment(const Vec3& p, const Vec3& dir) const { return pdfEnvironment(p, Vec3(0.f), dir); }

float LightSet::pdfEnvironment(const Vec3& /*p*/, const Vec3& n, const Vec3& dir) const {
  if (environment_ < 0) return 0.f;
  const float nn = glm::dot(n, n);
  return envPdf(nn > 0.f ? n / std::sqrt(nn) : Vec3(0.f), dir) * lights_[environment_].pSelect;
}

}  // namespace lucent
