#include "renderer/raster/Rasterizer.h"

#include <tbb/blocked_range.h>
#include <tbb/combinable.h>
#include <tbb/parallel_for.h>
#include <tbb/task_arena.h>

#include <cmath>
#include <optional>

#include "renderer/core/Error.h"
#include "renderer/core/Timer.h"
#include "renderer/geometry/Degenerate.h"
#include "renderer/geometry/Frame.h"
#include "renderer/raster/SamplePattern.h"
#include "renderer/raster/ShadowMap.h"
#include "renderer/raster/TileRasterizer.h"
#include "renderer/shading/NormalMap.h"

namespace lucent {

using namespace raster;

namespace {

// How the fragment stage shades a material (docs/raster.md). Diffuse, phong, mirror and dielectric: the
// nearest Blinn-Phong look kd/pi + ks (p+8)/(8 pi) (n.h)^p, plus what the constant environment adds:
// kd L_env (ambient) + envSpecular L_env (mirror-like reflection of it). Microfacet: its Bsdf itself,
// the path tracer's, lights through Bsdf::evalSplit and the environment through its directional albedo
// (the same GGX tables), so both modes agree.
struct PhongParams {
  Color kd{0.f}, ks{0.f};
  float p = 1.f;
  Color envSpecular{0.f};
  std::optional<Bsdf> bsdf;  // microfacet
};

PhongParams mapBsdf(const Bsdf& b) {
  PhongParams m;
  switch (b.type()) {
    case MaterialType::Diffuse:
      m.kd = b.diffuseColor();
      break;
    case MaterialType::Phong:
      m.kd = b.diffuseColor();
      m.ks = b.specularColor();
      m.p = b.exponent();
      break;
    case MaterialType::Mirror:
      // A perfect mirror reflects the environment; a point light shows as a tight highlight.
      m.ks = b.specularColor();
      m.p = 4096.f;
      m.envSpecular = b.specularColor();
      break;
    case MaterialType::Dielectric: {
      // Clear glass against a constant environment looks like that environment (reflected F plus
      // transmitted 1 - F); point lights give a Fresnel-weighted highlight.
      const float f0 = sqr((b.ior() - 1.f) / (b.ior() + 1.f));
      m.ks = Color(f0);
      m.p = 4096.f;
      m.envSpecular = Color(1.f);
      break;
    }
    case MaterialType::Microfacet:
      m.kd = b.diffuseColor();
      m.ks = b.specularColor();
      m.bsdf = b;
      break;
  }
  // A smooth microfacet surface has an infinite exponent; 1e5 is already a mirror-sharp highlight and
  // keeps pow() and the (p+8)/(8 pi) normalization finite.
  m.p = std::clamp(m.p, 0.f, 1e5f);
  return m;
}

struct RLight {
  enum Kind { Point, Directional, AreaPoint, Spot } kind = Point;
  Vec3 pos{0.f};
  Vec3 dir{0.f};              // directional: travel direction; area point: emitter normal; spot: axis
  Color power{0.f};           // point, spot: I (W/sr); directional: E; area point: Le * A_k
  SpotCones cones;            // spot
  int shadow = -1;            // index of the shadow map, -1 = unshadowed
  float spacing = 0.f;        // area point: distance between neighbouring representative points
  bool specularOnly = false;  // area point of an emitter whose diffuse part is computed exactly
  bool twoSided = false;      // area point: emits on both sides (else towards dir only)
  float darkInside = 0.f;     // one-sided emissive sphere: its radius (receivers inside see its back)
};

// A polygonal emitter with few triangles: its unshadowed irradiance is computed exactly (Lambert's
// formula for a polygon, after clipping it to the receiver's horizon).
struct AreaPolygon {
  std::vector<Vec3> tris;  // 3 vertices per triangle
  Color Le{0.f};
  int shadow = -1;
  bool twoSided = false;  // else only receivers on the side of each triangle's counter-clockwise normal
};

// Irradiance factor of a triangle of unit radiance at P with normal N: E = sum_i theta_i (Gamma_i . N) / 2
// over the edges of the part above the horizon (Lambert 1760; Arvo 1995). |.|: the caller decides which
// side emits.
float triangleIrradiance(const Vec3* q, const Vec3& P, const Vec3& N) {
  Vec3 poly[4];
  int n = 0;
  float d[3];
  for (int k = 0; k < 3; ++k) d[k] = glm::dot(N, q[k] - P);
  for (int k = 0; k < 3; ++k) {
    const int j = (k + 1) % 3;
    if (d[k] >= 0.f) poly[n++] = q[k] - P;
    if ((d[k] >= 0.f) != (d[j] >= 0.f)) {
      const float t = d[k] / (d[k] - d[j]);
      poly[n++] = (q[k] - P) + t * (q[j] - q[k]);
    }
  }
  if (n < 3) return 0.f;
  for (int k = 0; k < n; ++k) {
    const float len = glm::length(poly[k]);
    if (!(len > 0.f)) return 0.f;
    poly[k] /= len;
  }
  float sum = 0.f;
  for (int k = 0; k < n; ++k) {
    const Vec3& a = poly[k];
    const Vec3& b = poly[(k + 1) % n];
    const Vec3 c = glm::cross(a, b);
    const float cl = glm::length(c);
    if (!(cl > 1e-12f)) continue;
    const float theta = std::acos(std::clamp(glm::dot(a, b), -1.f, 1.f));
    sum += theta * glm::dot(c, N) / cl;
  }
  return 0.5f * std::abs(sum);
}

}  // namespace

struct Rasterizer::Impl {
  const SceneDesc& scene;
  const Camera& camera;
  const MaterialSet& materials;
  Plan plan;
  // The plan has no direct lighting (no light, or every material black): the lights add nothing, so
  // lighting() keeps only the ambient terms and runs no light loop, no shadow lookup.
  bool directLighting = true;
  RasterAov aov = RasterAov::Radiance;

  // Geometry, all shapes in one indexed buffer (spheres tessellated).
  std::vector<Vec3> positions, normals;  // normals zero where the mesh has none
  std::vector<Vec2> uvs;
  // Only when some mesh has them (else empty): tangents (zero where none: the fragment takes its
  // triangle's own, shading/NormalMap.h) and vertex colours (1 where none).
  std::vector<Vec4> tangents;
  std::vector<Color> colors;
  std::vector<std::uint32_t> indices;
  std::vector<std::uint32_t> triShape;     // per triangle
  std::vector<std::uint32_t> triMaterial;  // per triangle (keeps the fragment stage out of ShapeDesc)
  std::vector<std::uint32_t> vertShape;    // per vertex
  Bounds3 bounds;
  // Primitives dropped by buildGeometry (geometry/Degenerate.h), counted once per job.
  std::uint64_t degenerate = 0;

  // Per material.
  std::vector<PhongParams> baseParams;
  std::vector<bool> textured;
  std::vector<Color> emission;
  std::vector<bool> twoSided;
  std::vector<bool> normalMapped;      // Phong shading applies the normal map
  std::vector<bool> emissionTextured;  // the emission varies per texel
  AlphaTest alphaTest;                 // cut-outs (the plan's alpha_test)

  std::vector<RLight> lights;
  std::vector<AreaPolygon> polygons;
  std::vector<ShadowMap> shadowMaps;
  int firstShadow = -1;
  Color envRadiance{0.f};
  std::uint64_t pendingShadowPasses = 0;
  Counters pendingVertexCounters;  // the vertex stage's (once per job), added to the first pass
  RasterPassTimes times;
  double vertexMs = 0;  // the vertex stage's wall time (once per job)

  // Per-pass buffers, allocated once.
  std::vector<Vec4> clip;
  std::vector<Color> vertD, vertS;  // Gouraud: diffuse factor (times kd) and the rest, per vertex
  std::vector<Color> vertC;         // Gouraud: the vertex colour kd * D + S (without emission)
  std::unique_ptr<TileRasterizer> core;
  // Per thread slot, the tile's colour samples, quad-major like its depth keys: the quad holding pixel
  // (x, y) at ((y/2) * kTileSize/2 + x/2) * 12 S floats, then per sample index s 12 floats: red, green,
  // blue, each for the four pixels p = 2 dy + dx (lanes).
  std::vector<std::vector<float>> tileColor;
  std::size_t tileColorFloats() const { return std::size_t(kTileSize) * kTileSize * 3 * std::size_t(core->samples()); }
  bool perspective = true;
  Vec3 eye{0.f}, forward{0.f};

  std::unique_ptr<tbb::task_arena> arena;  // render.threads > 0: passes run on that many threads

  Impl(const SceneDesc& s, const Camera& c, const MaterialSet& m, const Plan& p)
      : scene(s), camera(c), materials(m), plan(p), directLighting(p.has(Effect::DirectLighting)) {}
  bool pass(std::uint64_t sampleIndex, Film& film, Counters& counters, const StopToken& stop);
  void prepare();
  void vertexStage();

  void buildGeometry();
  bool wantTangents = false, wantColors = false;
  void tessellateSphere(const ShapeDesc& shape, std::uint32_t shapeIndex);
  void buildLights();
  Vec3 viewDir(const Vec3& P) const { return perspective ? glm::normalize(eye - P) : -forward; }
  // Some material is textured and the plan evaluates textures.
  bool anyTexture() const {
    for (bool t : textured)
      if (t) return plan.has(Effect::Textures);
    return false;
  }

  PhongParams params(int material, const Vec2& uv, const UvDerivatives& d, Counters& counters) const {
    if (textured[material] && plan.has(Effect::Textures)) return mapBsdf(materials.bsdf(material, uv, d, counters));
    return baseParams[material];
  }
  // With a vertex colour multiplying the colour parameter.
  PhongParams params(int material, const Vec2& uv, const UvDerivatives& d, Counters& counters, const Color& tint) const {
    if (tint == Color(1.f)) return params(material, uv, d, counters);
    const bool tex = textured[material] && plan.has(Effect::Textures);
    return mapBsdf(materials.bsdf(material, tex ? uv : Vec2(0.f), d, counters, tint));
  }
  // Light reflected at P: D is the part multiplied by kd (irradiance / pi plus L_env), S the rest.
  void lighting(const Vec3& P, const Vec3& N, const Vec3& Ng, const Vec3& wo, const PhongParams& m, Color& D, Color& S,
                Counters& counters) const;
  float shadowVisibility(int map, const Vec3& P, const Vec3& Ng, Counters& counters) const {
    return shadowMaps[map].visibility(P, Ng, counters);
  }
  struct TileResolve;
  struct ColorShader;
  struct GouraudShader;
};

SphereTessellation sphereTessellation(const Camera& camera, const ShapeDesc& shape) {
  const float r = shape.radius;
  // Adaptive: about 4 pixels per edge along the silhouette at the sphere's projected size.
  float radiusPx;
  const CameraDesc& cd = camera.desc();
  if (cd.type == CameraType::Perspective) {
    const float dist = glm::length(shape.center - cd.position);
    const float tanHalf = std::tan(glm::radians(cd.fov_y) * 0.5f);
    radiusPx = r / std::max(dist - r, std::max(cd.near, 1e-6f * r)) * 0.5f * camera.height() / tanHalf;
  } else {
    radiusPx = r / (0.5f * cd.height) * 0.5f * camera.height();
  }
  if (!std::isfinite(radiusPx)) radiusPx = 1e6f;
  const int nLon = std::clamp(int(std::ceil(2.f * kPi * radiusPx / 4.f)), 24, 1024);
  return {nLon, std::max(12, nLon / 2)};
}

void Rasterizer::Impl::tessellateSphere(const ShapeDesc& shape, std::uint32_t shapeIndex) {
  const float r = shape.radius;  // not degenerate: buildGeometry checked
  // Named copies, not a structured binding: clang 14 (the sanitizer build) cannot capture a binding in
  // the lambda below.
  const SphereTessellation tess = sphereTessellation(camera, shape);
  const int nLon = tess.nLon, nLat = tess.nLat;
  const std::uint32_t base = static_cast<std::uint32_t>(positions.size());
  for (int i = 0; i <= nLat; ++i) {
    const float theta = kPi * float(i) / float(nLat);
    for (int j = 0; j <= nLon; ++j) {
      const float phi = 2.f * kPi * float(j) / float(nLon);
      const Vec3 n(std::sin(theta) * std::cos(phi), std::cos(theta), std::sin(theta) * std::sin(phi));
      positions.push_back(shape.center + r * n);
      normals.push_back(n);
      uvs.push_back(Vec2(float(j) / float(nLon), float(i) / float(nLat)));
      if (wantTangents) tangents.push_back(Vec4(0.f));
      if (wantColors) colors.push_back(Color(1.f));
      vertShape.push_back(shapeIndex);
      bounds.extend(shape.center + r * n);
    }
  }
  auto id = [&](int i, int j) { return base + std::uint32_t(i * (nLon + 1) + j); };
  for (int i = 0; i < nLat; ++i)
    for (int j = 0; j < nLon; ++j) {
      // Counter-clockwise seen from outside (front faces for back-face culling).
      const std::uint32_t a = id(i, j), b = id(i, j + 1), c = id(i + 1, j), d = id(i + 1, j + 1);
      if (i != 0) {
        indices.insert(indices.end(), {a, b, c});
        triShape.push_back(shapeIndex);
      }
      if (i != nLat - 1) {
        indices.insert(indices.end(), {b, d, c});
        triShape.push_back(shapeIndex);
      }
    }
}

void Rasterizer::Impl::buildGeometry() {
  const bool gouraud = scene.render.shading == ShadingFrequency::Gouraud;
  std::size_t nv = 0, nt = 0;
  for (const ShapeDesc& s : scene.shapes)
    if (s.type == ShapeType::Mesh) nv += s.mesh.positions.size(), nt += s.mesh.triangleCount();
  positions.reserve(nv), normals.reserve(nv), uvs.reserve(nv), vertShape.reserve(nv);
  for (const ShapeDesc& s : scene.shapes) {
    wantTangents = wantTangents || s.mesh.hasTangents();
    wantColors = wantColors || s.mesh.hasColors();
  }
  indices.reserve(3 * nt), triShape.reserve(nt);
  for (std::uint32_t si = 0; si < scene.shapes.size(); ++si) {
    const ShapeDesc& s = scene.shapes[si];
    // Degenerate primitives (the definition TraceScene uses) are dropped here, before any buffer sees
    // them, and counted once: no per-pass stage meets them, so they make no fragment and no NaN.
    if (s.type == ShapeType::Sphere) {
      if (isDegenerateSphere(s.center, s.radius))
        ++degenerate;
      else
        tessellateSphere(s, si);
      continue;
    }
    const TriangleMesh& m = s.mesh;
    const std::uint32_t base = static_cast<std::uint32_t>(positions.size());
    for (std::size_t v = 0; v < m.positions.size(); ++v) {
      // An unusable (non-finite, out-of-range) vertex is referenced by no kept triangle; it is zeroed so
      // that neither the vertex stage nor the scene bounds (shadow-map fitting) ever see it.
      const bool usable = isUsableVertex(m.positions[v]);
      positions.push_back(usable ? m.positions[v] : Vec3(0.f));
      // Zero (no normal, or a zero / NaN one): the fragment stage uses the face normal.
      const Vec3 n = m.hasNormals() && isFinite(m.normals[v]) ? unitOrZero(m.normals[v]) : Vec3(0.f);
      normals.push_back(n);
      uvs.push_back(m.hasUvs() ? m.uvs[v] : Vec2(0.f));
      if (wantTangents) tangents.push_back(m.hasTangents() ? m.tangents[v] : Vec4(0.f));
      if (wantColors) colors.push_back(m.hasColors() ? m.colors[v] : Color(1.f));
      vertShape.push_back(si);
      if (usable) bounds.extend(m.positions[v]);
    }
    for (std::size_t t = 0; t < m.triangleCount(); ++t) {
      const std::optional<Vec3> ng = triangleNormal(m, t);
      if (!ng) {
        ++degenerate;
        continue;
      }
      const std::uint32_t* tri = &m.indices[3 * t];
      const bool missingNormal = normals[base + tri[0]] == Vec3(0.f) || normals[base + tri[1]] == Vec3(0.f) ||
                                 normals[base + tri[2]] == Vec3(0.f);
      if (gouraud && missingNormal) {
        // Gouraud lights vertices, and a vertex without a normal may be shared by faces facing anywhere:
        // this triangle gets its own three vertices carrying its geometric normal, as every other mode
        // shades it (a triangle with a zero or missing vertex normal uses its geometric normal).
        for (int k = 0; k < 3; ++k) {
          const std::uint32_t v = base + tri[k];
          const Vec3 p = positions[v];
          const Vec2 uv = uvs[v];
          indices.push_back(static_cast<std::uint32_t>(positions.size()));
          positions.push_back(p);
          normals.push_back(*ng);
          uvs.push_back(uv);
          if (wantTangents) {
            const Vec4 tv = tangents[v];  // a copy: push_back may reallocate
            tangents.push_back(tv);
          }
          if (wantColors) {
            const Color cv = colors[v];
            colors.push_back(cv);
          }
          vertShape.push_back(si);
        }
      } else {
        for (int k = 0; k < 3; ++k) indices.push_back(base + tri[k]);
      }
      triShape.push_back(si);
    }
  }
}

void Rasterizer::Impl::buildLights() {
  const bool maps = plan.has(Effect::ShadowMaps);
  const bool soft = plan.has(Effect::SoftShadows);
  // 4096^2 x 6 faces x 4 bytes = 384 MiB for a cube map: the largest this allows.
  const int size = std::clamp(scene.render.shadow_map_size, 16, 4096);
  ShadowGeometry geo{&positions, &indices, &triShape};
  geo.alpha = &alphaTest;
  Counters shadowCounters;
  auto addMap = [&](ShadowMap m, std::uint32_t exclude) {
    geo.excludeGroup = exclude;
    m.render(geo, shadowCounters);
    shadowMaps.push_back(std::move(m));
    return int(shadowMaps.size()) - 1;
  };
  for (const LightDesc& l : scene.lights) {
    const float radius = soft ? l.radius : 0.f;
    if (l.type == LightType::Environment) {
      envRadiance += l.radiance;
      continue;
    }
    RLight r;
    if (l.type == LightType::Point) {
      r.kind = RLight::Point;
      r.pos = l.position;
      r.power = l.intensity;
      if (maps && l.shadows) r.shadow = addMap(ShadowMap::cube(l.position, bounds, size, radius), 0xffffffffu);
    } else if (l.type == LightType::Spot) {
      r.kind = RLight::Spot;
      r.cones = SpotCones(l);
      r.dir = glm::normalize(l.direction);
      r.pos = l.position;
      r.power = l.intensity;
      if (maps && l.shadows)
        r.shadow = addMap(ShadowMap::spot(l.position, r.dir, l.outer_angle, bounds, size, radius), 0xffffffffu);
    } else {
      r.kind = RLight::Directional;
      r.dir = glm::normalize(l.direction);
      r.power = l.irradiance;
      if (maps && l.shadows) r.shadow = addMap(ShadowMap::directional(r.dir, bounds, size, radius), 0xffffffffu);
    }
    lights.push_back(r);
  }
  // Area lights: each emissive shape becomes a handful of representative points (stratified by area)
  // with intensity Le * A_k * |cos| (a patch of area A_k and radiance Le); one cube shadow map at its
  // area-weighted centre, with PCSS from its equivalent disk radius, excluding the emitter itself.
  for (std::uint32_t si = 0; si < scene.shapes.size(); ++si) {
    const ShapeDesc& s = scene.shapes[si];
    Color Le = materials.emission(s.material);
    // An emissive texture: the representative points carry its mean (its texels are seen directly).
    if (const Texture* t = materials.emissionTexture(s.material)) Le *= t->average();
    if (!(maxComponent(Le) > 0.f)) continue;
    const bool twoSided = materials.desc(s.material).two_sided;
    if (s.type == ShapeType::Sphere) {
      if (isDegenerateSphere(s.center, s.radius)) continue;  // dropped and counted by buildGeometry
      RLight r;
      r.kind = RLight::Point;  // a uniform sphere has intensity Le * pi r^2 in every direction
      r.pos = s.center;
      r.power = Le * kPi * s.radius * s.radius;
      if (!twoSided) r.darkInside = s.radius;
      if (maps) r.shadow = addMap(ShadowMap::cube(s.center, bounds, size, soft ? s.radius : 0.f), si);
      lights.push_back(r);
      continue;
    }
    // The triangles buildGeometry kept (a degenerate one has no area and no normal to emit along).
    const TriangleMesh& m = s.mesh;
    std::vector<Vec3> corners;  // 3 per triangle
    for (std::size_t t = 0; t < m.triangleCount(); ++t)
      if (!isDegenerateTriangle(m, t))
        for (int k = 0; k < 3; ++k) corners.push_back(m.positions[m.indices[3 * t + k]]);
    const std::size_t nTris = corners.size() / 3;
    std::vector<double> cdf;
    double total = 0.0;
    DVec3 centre(0.0);
    for (std::size_t t = 0; t < nTris; ++t) {
      const Vec3 a = corners[3 * t], b = corners[3 * t + 1], c = corners[3 * t + 2];
      const double area = 0.5 * glm::length(glm::cross(b - a, c - a));
      total += std::isfinite(area) ? area : 0.0;
      centre += DVec3((a + b + c) / 3.f) * (std::isfinite(area) ? area : 0.0);
      cdf.push_back(total);
    }
    if (!(total > 0.0)) continue;
    centre /= total;
    int shadow = -1;
    if (maps) {
      const float rad = soft ? float(std::sqrt(total / kPi)) : 0.f;
      shadow = addMap(ShadowMap::cube(Vec3(centre), bounds, size, rad), si);
    }
    // Few triangles: the diffuse part exactly, the points only for highlights.
    const bool exact = nTris <= 16;
    if (exact) {
      AreaPolygon poly;
      poly.Le = Le;
      poly.shadow = shadow;
      poly.twoSided = twoSided;
      poly.tris = corners;
      polygons.push_back(std::move(poly));
    }
    const int K = 16;
    for (int k = 0; k < K; ++k) {
      const Vec2 u = passJitter(std::uint64_t(k), 1.f) + Vec2(0.5f);  // R2 points in [0,1)^2
      const double target = (double(k) + 0.5) / K * total;
      const std::size_t t =
          std::min<std::size_t>(std::lower_bound(cdf.begin(), cdf.end(), target) - cdf.begin(), nTris - 1);
      const Vec3 a = corners[3 * t], b = corners[3 * t + 1], c = corners[3 * t + 2];
      const float su = std::sqrt(u.x);
      RLight r;
      r.kind = RLight::AreaPoint;
      r.pos = (1.f - su) * a + su * (1.f - u.y) * b + su * u.y * c;
      r.dir = glm::normalize(glm::cross(b - a, c - a));
      r.power = Le * float(total / K);
      r.shadow = shadow;
      r.spacing = float(std::sqrt(total / K));
      r.specularOnly = exact;
      r.twoSided = twoSided;
      lights.push_back(r);
    }
  }
  for (const RLight& r : lights)
    if (r.shadow >= 0) {
      firstShadow = r.shadow;
      break;
    }
  pendingShadowPasses = shadowCounters[Counters::shadow_map_passes];
}

void Rasterizer::Impl::lighting(const Vec3& P, const Vec3& N, const Vec3& Ng, const Vec3& wo, const PhongParams& m,
                                Color& D, Color& S, Counters& counters) const {
  // Microfacet: in the shading frame of N (wo kept just above it where an interpolated normal turns
  // away from the eye).
  const Bsdf* bsdf = m.bsdf ? &*m.bsdf : nullptr;
  Frame frame;
  Vec3 woL(0.f, 0.f, 1.f);
  if (bsdf) {
    frame = Frame::fromNormal(N);
    woL = frame.toLocal(wo);
    if (!(woL.z > 1e-4f)) woL = glm::normalize(Vec3(woL.x, woL.y, 1e-4f));
    const float d = bsdf->diffuseAlbedoFactor(woL);
    D = envRadiance * d;
    S = (bsdf->albedo(woL) - m.kd * d) * envRadiance;
  } else {
    D = envRadiance;  // ambient: kd * L_env
    S = m.envSpecular * envRadiance;
  }
  if (!directLighting) return;
  float vis[8];
  int visN = std::min<int>(8, int(shadowMaps.size()));
  for (int i = 0; i < visN; ++i) vis[i] = -1.f;  // not evaluated yet
  const bool spec = bsdf || maxComponent(m.ks) > 0.f;
  auto visibility = [&](int map) {
    if (map < 0) return 1.f;
    if (map >= visN) return shadowVisibility(map, P, Ng, counters);
    if (vis[map] < 0.f) vis[map] = shadowVisibility(map, P, Ng, counters);
    return vis[map];
  };
  for (const AreaPolygon& a : polygons) {
    float F = 0.f;
    Vec3 centroid(0.f);
    for (std::size_t t = 0; t < a.tris.size(); t += 3) {
      const Vec3* q = &a.tris[t];
      // One-sided: P behind the triangle's plane sees its back, which sends nothing.
      if (!a.twoSided && !(glm::dot(glm::cross(q[1] - q[0], q[2] - q[0]), P - q[0]) > 0.f)) continue;
      const float Ft = triangleIrradiance(q, P, N);
      F += Ft;
      centroid += Ft * (q[0] + q[1] + q[2]);
    }
    if (!(F > 0.f)) continue;
    const float v = visibility(a.shadow);
    float d = kInvPi;
    if (bsdf) {
      // The albedo-scaling weight of the diffuse base at the emitter's irradiance-weighted direction.
      const Vec3 wi = glm::normalize(centroid / (3.f * F) - P);
      const Vec3 wiL = frame.toLocal(wi);
      if (wiL.z > 0.f) bsdf->evalSplit(woL, wiL, d);
    }
    D += a.Le * (F * v * d);
  }
  for (const RLight& l : lights) {
    if (l.specularOnly && !spec) continue;
    Vec3 wi;
    Color E;  // irradiance at normal incidence
    float p = m.p;
    float minAlpha = 0.f;
    if (l.kind == RLight::Directional) {
      wi = -l.dir;
      E = l.power;
    } else {
      const Vec3 d = l.pos - P;
      const float r2 = glm::dot(d, d);
      if (!(r2 > 0.f) || r2 < l.darkInside * l.darkInside) continue;
      const float invR = 1.f / std::sqrt(r2);
      wi = d * invR;
      E = l.power * (invR * invR);
      if (l.kind == RLight::Spot) {
        const float falloff = l.cones.falloff(-glm::dot(l.dir, wi));
        if (!(falloff > 0.f)) continue;  // outside the outer cone: no lookup in its shadow map
        E *= falloff;
      }
      if (l.kind == RLight::AreaPoint) {
        E *= l.twoSided ? std::abs(glm::dot(l.dir, wi)) : std::max(0.f, -glm::dot(l.dir, wi));
        // A highlight lobe narrower than the angle between neighbouring representative points would
        // show them as separate dots on a glossy surface: widen it to that angle (p ~ 2 / angle^2, GGX
        // alpha ~ angle; both normalizations keep the energy).
        p = std::min(p, 2.f * r2 / (l.spacing * l.spacing));
        minAlpha = l.spacing * invR;
      }
    }
    const float cosI = glm::dot(N, wi);
    if (!(cosI > 0.f) || glm::dot(Ng, wi) <= 0.f) continue;
    const float v = visibility(l.shadow);
    if (v <= 0.f) continue;
    const Color Ei = E * (cosI * v);
    if (bsdf) {
      float d = 0.f;
      const Color rest = bsdf->evalSplit(woL, frame.toLocal(wi), d, minAlpha);
      if (!l.specularOnly) D += Ei * d;
      S += rest * Ei;
      continue;
    }
    if (!l.specularOnly) D += Ei * kInvPi;
    if (spec) {
      const Vec3 h = glm::normalize(wo + wi);
      const float nh = std::max(0.f, glm::dot(N, h));
      S += m.ks * ((p + 8.f) * (1.f / (8.f * kPi)) * std::pow(nh, p)) * Ei;
    }
  }
}

// What the colour shaders share: the tile colour target and the resolve of each tile into the film.
struct Rasterizer::Impl::TileResolve {
  Rasterizer::Impl* im;
  Film* film;
  int S;
  Color background;

  // The colour buffer is not cleared: a sample no triangle wrote still has the cleared depth key, and
  // the resolve takes the background there (the colour pass always tests depth, so every written sample
  // has a finite key).
  void beginTile(TileContext& ctx) { ctx.color = im->tileColor[ctx.slot].data(); }
  // The 12 S colour floats of the quad with top-left pixel (x, y).
  float* quadColor(const TileContext& ctx, int x, int y) const {
    return ctx.color + (std::size_t((y - ctx.y0) >> 1) * (kTileSize / 2) + std::size_t((x - ctx.x0) >> 1)) * 12 * S;
  }
  float* quadColor(const TileContext& ctx, const Quad& q) const { return ctx.color + std::size_t(q.index) * 12 * S; }
  void write(const TileContext& ctx, const Quad& q, int p, const Color& c) const {
    float* dst = quadColor(ctx, q) + p;
    for (std::uint32_t mask = q.mask[p]; mask; mask &= mask - 1) {
      float* d = dst + 12 * __builtin_ctz(mask);
      d[0] = c.x, d[4] = c.y, d[8] = c.z;
    }
  }

  // Per quad: the mean of its samples (the background where no triangle wrote one), four pixels in
  // lanes, added to the film pixel by pixel.
  void endTile(TileContext& ctx) {
    switch (S) {
      case 1: resolveTile<1>(ctx); break;
      case 4: resolveTile<4>(ctx); break;
      default: resolveTile<raster::kMaxMsaa>(ctx); break;
    }
    ctx.counters->add(Counters::samples, std::uint64_t(ctx.x1 - ctx.x0) * std::uint64_t(ctx.y1 - ctx.y0));
  }
  template <int kS>
  void resolveTile(TileContext& ctx) {
    using raster::detail::V4f;
    using raster::detail::V4i;
    using raster::detail::loadf;
    using raster::detail::splatf;
    const DepthBuffer& depth = *ctx.depth;
    const float inv = 1.f / float(kS);
    const V4f clear = splatf(DepthBuffer::kClear);
    const V4f bg[3] = {splatf(background.x), splatf(background.y), splatf(background.z)};
    for (int y = ctx.y0; y < ctx.y1; y += 2) {
      const bool row1 = y + 1 < ctx.y1;
      for (int x = ctx.x0; x < ctx.x1; x += 2) {
        // The film is the one large structure a pass touches (its pixels are far apart from one row to
        // the next): fetch the next quad row's pixels ahead.
        if (y + 2 < ctx.y1) {
          film->prefetchForWrite(x, y + 2);
          if (y + 3 < ctx.y1) film->prefetchForWrite(x, y + 3);
        }
        const float* src = quadColor(ctx, x, y);
        const float* keys = depth.quad(x - ctx.x0, y - ctx.y0);
        V4f sum[3] = {splatf(0.f), splatf(0.f), splatf(0.f)};
        for (int s = 0; s < kS; ++s) {
          const V4i empty = loadf(keys + 4 * s) == clear;
          for (int k = 0; k < 3; ++k) sum[k] += empty ? bg[k] : loadf(src + 12 * s + 4 * k);
        }
        if constexpr (kS > 1)
          for (int k = 0; k < 3; ++k) sum[k] *= inv;
        // Finite lanes: x - x is 0 (NaN for an infinity or a NaN).
        const V4i finite = ((sum[0] - sum[0]) == 0.f) & ((sum[1] - sum[1]) == 0.f) & ((sum[2] - sum[2]) == 0.f);
        const bool col1 = x + 1 < ctx.x1;
        if (col1 && row1 && raster::detail::bits(finite) == 15u) {
          film->addSample(x, y, Color(sum[0][0], sum[1][0], sum[2][0]));
          film->addSample(x + 1, y, Color(sum[0][1], sum[1][1], sum[2][1]));
          film->addSample(x, y + 1, Color(sum[0][2], sum[1][2], sum[2][2]));
          film->addSample(x + 1, y + 1, Color(sum[0][3], sum[1][3], sum[2][3]));
          continue;
        }
        for (int p = 0; p < 4; ++p) {
          if (((p & 1) && !col1) || ((p >> 1) && !row1)) continue;
          if (!finite[p]) {
            ctx.counters->add(Counters::nan_samples);
            continue;
          }
          film->addSample(x + (p & 1), y + (p >> 1), Color(sum[0][p], sum[1][p], sum[2][p]));
        }
      }
    }
  }
};

// Gouraud shading of untextured radiance (the common fast case): the colour is the interpolated vertex
// colour, so a triangle maps its three vertex colours to its set-up vertices once, and a quad is three
// dot products in the four lanes and a masked store per sample index.
struct Rasterizer::Impl::GouraudShader : TileResolve {
  static constexpr bool kNeedsBary = false;
  struct State {
    raster::detail::V4f c[3][3];  // [set-up vertex][channel], splat over the lanes
  };

  State triangle(const SetupTriangle& t, const Vec3* clipRows, TileContext&) const {
    const auto& I = *im;
    const std::uint32_t prim = t.prim;
    const std::uint32_t i0 = I.indices[3 * prim], i1 = I.indices[3 * prim + 1], i2 = I.indices[3 * prim + 2];
    const int material = I.triMaterial[prim];
    const Vec3 &p0 = I.positions[i0], &p1 = I.positions[i1], &p2 = I.positions[i2];
    // Emission leaves the front (counter-clockwise) side only unless two-sided (CONTRACT §2); the eye
    // is on one side of the triangle's plane, so one test per triangle.
    Color Le(0.f);
    if (maxComponent(I.emission[material]) > 0.f &&
        (I.twoSided[material] || glm::dot(glm::cross(p1 - p0, p2 - p0), I.viewDir(p0)) > 0.f))
      Le = I.emission[material];
    const Color C[3] = {I.vertC[i0] + Le, I.vertC[i1] + Le, I.vertC[i2] + Le};
    // The set-up vertex v in the original triangle's barycentrics: a clipped vertex's row, else a corner
    // (vertices 1 and 2 exchanged when setup swapped them).
    State st;
    for (int v = 0; v < 3; ++v) {
      Color c;
      if (clipRows) {
        c = (clipRows[v].x * C[0] + clipRows[v].y * C[1]) + clipRows[v].z * C[2];
      } else {
        c = C[t.swapped && v ? 3 - v : v];
      }
      for (int k = 0; k < 3; ++k) st.c[v][k] = raster::detail::splatf(c[k]);
    }
    return st;
  }

  void quad(const Quad& q, const State& st, TileContext& ctx) const {
    using raster::detail::V4f;
    using raster::detail::loadf;
    using raster::detail::storef;
    static constexpr std::uint8_t kPixels[16] = {0, 1, 1, 2, 1, 2, 2, 3, 1, 2, 2, 3, 2, 3, 3, 4};  // popcount
    ctx.counters->add(Counters::fragments, kPixels[q.covered]);
    V4f c[3];
    for (int k = 0; k < 3; ++k) c[k] = (q.b[0] * st.c[0][k] + q.b[1] * st.c[1][k]) + q.b[2] * st.c[2][k];
    float* dst = quadColor(ctx, q);
    for (int s = 0; s < S; ++s, dst += 12) {
      const raster::detail::V4i m = q.won[s];
      if (!raster::detail::bits(m)) continue;
      for (int k = 0; k < 3; ++k) storef(dst + 4 * k, m ? c[k] : loadf(dst + 4 * k));
    }
  }
};

// The colour shader of a pass (every shading frequency, material and AOV): shades once per pixel per
// triangle, writes the colour to the samples the triangle won.
struct Rasterizer::Impl::ColorShader : TileResolve {
  static constexpr bool kNeedsBary = true;
  ShadingFrequency freq;
  std::uint64_t pass = 0;

  // Cut-outs (TileRasterizer::rasterize): the fragment kill before the depth write.
  bool anyAlphaTested() const { return im->alphaTest.any(); }
  bool alphaTested(const SetupTriangle& t) const { return im->alphaTest.triangle(t.prim); }
  unsigned alphaKeep(const Quad& q, TileContext&) const { return im->alphaTest.keep(q, pass); }

  void quad(const Quad& q, TileContext& ctx) {
    const auto& I = *im;
    Counters& counters = *ctx.counters;
    const std::uint32_t prim = q.tri->prim;
    const std::uint32_t i0 = I.indices[3 * prim], i1 = I.indices[3 * prim + 1], i2 = I.indices[3 * prim + 2];
    const int material = I.triMaterial[prim];
    const bool tex = I.textured[material] && I.plan.has(Effect::Textures);
    // uvs at the four pixels and the per-quad derivatives (as GPUs take them), for textures.
    Vec2 uv[4] = {Vec2(0.f), Vec2(0.f), Vec2(0.f), Vec2(0.f)};
    UvDerivatives d;
    if (tex || I.aov == RasterAov::Uv) {
      const Vec2 &t0 = I.uvs[i0], &t1 = I.uvs[i1], &t2 = I.uvs[i2];
      for (int p = 0; p < 4; ++p) uv[p] = q.bary[p].x * t0 + q.bary[p].y * t1 + q.bary[p].z * t2;
      if (q.valid[0] && q.valid[1])
        d.dUVdx = uv[1] - uv[0];
      else if (q.valid[2] && q.valid[3])
        d.dUVdx = uv[3] - uv[2];
      if (q.valid[0] && q.valid[2])
        d.dUVdy = uv[2] - uv[0];
      else if (q.valid[1] && q.valid[3])
        d.dUVdy = uv[3] - uv[1];
    }
    const Vec3 &p0 = I.positions[i0], &p1 = I.positions[i1], &p2 = I.positions[i2];
    // Emission leaves the front (counter-clockwise) side only unless two-sided (CONTRACT §2); the eye
    // is on one side of the triangle's plane, so one test per triangle.
    const bool emitsToEye = I.twoSided[material] || glm::dot(glm::cross(p1 - p0, p2 - p0), I.viewDir(p0)) > 0.f;
    const Color Le = emitsToEye ? I.emission[material] : Color(0.f);
    const bool texLe = tex && I.emissionTextured[material] && emitsToEye;
    const bool tinted = !I.colors.empty();
    auto tintAt = [&](int p) {
      const Vec3& b = q.bary[p];
      return b.x * I.colors[i0] + b.y * I.colors[i1] + b.z * I.colors[i2];
    };
    auto emissionAt = [&](int p) {
      if (!texLe) return Le;
      counters.add(Counters::texture_samples);
      return Le * I.materials.emissionTexture(material)->evaluate(uv[p], d);
    };
    auto write = [&](int p, const Color& c) { TileResolve::write(ctx, q, p, c); };
    if (freq == ShadingFrequency::Gouraud && I.aov == RasterAov::Radiance) {
      // Vertex-lit: only the interpolated vertex colours and the per-pixel texture.
      if (!tex && !tinted) {
        // The whole quad at once, one lane per pixel (the same arithmetic, in the same order, as below).
        using raster::detail::V4f;
        const V4f w0 = raster::detail::loadf(q.w[0]), w1 = raster::detail::loadf(q.w[1]),
                  w2 = raster::detail::loadf(q.w[2]);
        const Color &D0 = I.vertD[i0], &D1 = I.vertD[i1], &D2 = I.vertD[i2];
        const Color &S0 = I.vertS[i0], &S1 = I.vertS[i1], &S2 = I.vertS[i2];
        const Color kd = I.baseParams[material].kd;
        V4f c[3];
        for (int k = 0; k < 3; ++k) {
          const V4f D = (w0 * D0[k] + w1 * D1[k]) + w2 * D2[k];
          const V4f Sp = (w0 * S0[k] + w1 * S1[k]) + w2 * S2[k];
          c[k] = (kd[k] * D + Sp) + Le[k];
        }
        for (int p = 0; p < 4; ++p) {
          if (!q.mask[p]) continue;
          counters.add(Counters::fragments);
          write(p, Color(c[0][p], c[1][p], c[2][p]));
        }
        return;
      }
      for (int p = 0; p < 4; ++p) {
        if (!q.mask[p]) continue;
        counters.add(Counters::fragments);
        const Vec3 b = q.bary[p];
        const Color D = b.x * I.vertD[i0] + b.y * I.vertD[i1] + b.z * I.vertD[i2];
        const Color Sp = b.x * I.vertS[i0] + b.y * I.vertS[i1] + b.z * I.vertS[i2];
        Color kd = tex ? I.params(material, uv[p], d, counters).kd : I.baseParams[material].kd;
        if (tinted) kd *= tintAt(p);
        write(p, kd * D + Sp + emissionAt(p));
      }
      return;
    }
    Vec3 Ng = glm::cross(p1 - p0, p2 - p0);
    const float ngl = glm::length(Ng);
    if (ngl > 0.f && std::isfinite(ngl)) {
      Ng /= ngl;
    } else {
      // buildGeometry kept only triangles with a normal in double; only a tiny one whose float cross
      // product underflows gets here, and it takes that normal.
      const std::optional<Vec3> n = triangleNormal(p0, p1, p2);
      if (!n) return;  // unreachable for kept triangles; never shade without a normal
      Ng = *n;
    }
    for (int p = 0; p < 4; ++p) {
      if (!q.mask[p]) continue;
      counters.add(Counters::fragments);
      const Vec3 b = q.bary[p];
      Color c;
      const Vec3 P = b.x * p0 + b.y * p1 + b.z * p2;
      const Vec3 wo = I.viewDir(P);
      const Vec3 ng = glm::dot(Ng, wo) >= 0.f ? Ng : -Ng;  // two-sided: the side the camera sees
      Vec3 N = ng;
      const Vec3 &n0 = I.normals[i0], &n1 = I.normals[i1], &n2 = I.normals[i2];
      Vec3 nMesh = Ng;  // the normal as the mesh has it (not turned to the camera's side)
      if (freq != ShadingFrequency::Flat && n0 != Vec3(0.f) && n1 != Vec3(0.f) && n2 != Vec3(0.f)) {
        const Vec3 n = b.x * n0 + b.y * n1 + b.z * n2;
        const float len = glm::length(n);
        if (len > 0.f) N = glm::dot(n, ng) >= 0.f ? n / len : -n / len, nMesh = n / len;
      }
      if (tex && freq == ShadingFrequency::Phong && I.normalMapped[material]) {
        // Normal map (Phong shading only): in the mesh's own frame, then turned like N.
        Vec4 t(0.f);
        if (!I.tangents.empty() && Vec3(I.tangents[i0]) != Vec3(0.f)) {
          const Vec4 &t0 = I.tangents[i0], &t1 = I.tangents[i1], &t2 = I.tangents[i2];
          t = Vec4(b.x * Vec3(t0) + b.y * Vec3(t1) + b.z * Vec3(t2), t0.w);
        } else {
          t = triangleTangent(p0, p1, p2, I.uvs[i0], I.uvs[i1], I.uvs[i2], nMesh);
        }
        const Vec3 mapped = I.materials.mappedNormal(material, uv[p], d, nMesh, Ng, t, counters);
        N = glm::dot(nMesh, ng) >= 0.f ? mapped : -mapped;
      }
      if (I.aov == RasterAov::Uv) {
        c = Color(uv[p].x, uv[p].y, 0.f);
      } else if (I.aov == RasterAov::Normal) {
        c = N * 0.5f + Vec3(0.5f);
      } else if (I.aov == RasterAov::ShadowVisibility) {
        c = Color(I.firstShadow >= 0 ? I.shadowVisibility(I.firstShadow, P, ng, counters) : 1.f);
      } else {
        const PhongParams m = tinted ? I.params(material, uv[p], d, counters, tintAt(p)) : I.params(material, uv[p], d, counters);
        Color D, Sp;
        if (freq == ShadingFrequency::Flat) {
          // One lighting evaluation per triangle, at its centroid (per pixel only the texture varies).
          const Vec3 Pc = (p0 + p1 + p2) * (1.f / 3.f);
          I.lighting(Pc, ng, ng, I.viewDir(Pc), m, D, Sp, counters);
        } else {
          I.lighting(P, N, ng, wo, m, D, Sp, counters);
        }
        c = m.kd * D + Sp + emissionAt(p);
      }
      write(p, c);
    }
  }
};

Rasterizer::Rasterizer(const SceneDesc& scene, const Camera& camera, const MaterialSet& materials, const Plan& plan)
    : impl_(std::make_unique<Impl>(scene, camera, materials, plan)) {
  if (scene.render.threads > 0) {
    impl_->arena = std::make_unique<tbb::task_arena>(scene.render.threads);
    impl_->arena->execute([&] { impl_->prepare(); });
  } else {
    impl_->prepare();
  }
}

// Everything done once per job: geometry, materials, lights and shadow maps, the buffers.
void Rasterizer::Impl::prepare() {
  Impl& I = *this;
  I.perspective = camera.desc().type == CameraType::Perspective;
  I.eye = camera.position();
  I.forward = camera.forward();
  I.buildGeometry();
  Counters scratch;
  for (std::size_t m = 0; m < materials.size(); ++m) {
    const MaterialDesc& md = materials.desc(int(m));
    const bool tex = md.isTextured();
    I.textured.push_back(tex);
    I.baseParams.push_back(mapBsdf(materials.bsdf(int(m), Vec2(0.f), UvDerivatives{}, scratch)));
    I.emission.push_back(materials.emission(int(m)));
    I.twoSided.push_back(md.two_sided);
    I.normalMapped.push_back(materials.hasNormalMap(int(m)));
    I.emissionTextured.push_back(materials.hasEmissionTexture(int(m)));
  }
  I.triMaterial.resize(I.triShape.size());
  for (std::size_t t = 0; t < I.triShape.size(); ++t)
    I.triMaterial[t] = std::uint32_t(scene.shapes[I.triShape[t]].material);
  if (plan.has(Effect::AlphaTest)) {
    bool any = false;
    I.alphaTest.tested.assign(materials.size(), 0);
    for (std::size_t m = 0; m < materials.size(); ++m)
      if (materials.isAlphaTested(int(m))) I.alphaTest.tested[m] = 1, any = true;
    if (any) {
      I.alphaTest.materials = &materials;
      I.alphaTest.uvs = &I.uvs;
      I.alphaTest.indices = &I.indices;
      I.alphaTest.triMaterial = &I.triMaterial;
    }
  }
  I.buildLights();
  I.clip.resize(I.positions.size());
  if (scene.render.shading == ShadingFrequency::Gouraud) {
    I.vertD.resize(I.positions.size());
    I.vertS.resize(I.positions.size());
    I.vertC.resize(I.positions.size());
  }
  I.core = std::make_unique<TileRasterizer>(camera.width(), camera.height(), scene.render.msaa, I.triShape.size());
  I.core->ensureSlots();
  // Helper pixels (derivatives) only matter for textured materials.
  I.core->setHelperPixels(I.anyTexture());
  I.tileColor.resize(I.core->slots());
  for (auto& b : I.tileColor) b.assign(I.tileColorFloats(), 0.f);
  // A dry run of the geometry stage sizes (and touches) the per-chunk triangle and bin arrays now, so
  // the passes allocate nothing.
  vertexStage();
  GeometryInput in{I.clip.data(), I.indices.data(), I.triShape.size()};
  if (I.perspective) in.nearW = camera.desc().near, in.farW = camera.desc().far;
  in.vertices = I.clip.size();
  Counters dry;
  I.core->geometry(in, Vec2(0.f), I.perspective, scene.render.cull_backfaces, dry);
}

// Vertex stage, once per job: model = identity (world-space meshes), then view and projection; Gouraud
// lighting per vertex (the lights, shadow maps and camera are fixed for the job).
void Rasterizer::Impl::vertexStage() {
  Impl& I = *this;
  Timer timer;
  const Mat4 vp = I.camera.projection() * I.camera.view();
  const bool gouraud = I.scene.render.shading == ShadingFrequency::Gouraud;
  tbb::combinable<Counters> vcount;
  tbb::parallel_for(tbb::blocked_range<std::size_t>(0, I.positions.size(), 4096), [&](const auto& r) {
    Counters& c = vcount.local();
    for (std::size_t v = r.begin(); v < r.end(); ++v) {
      I.clip[v] = vp * Vec4(I.positions[v], 1.f);
      if (gouraud) {
        const Vec3& P = I.positions[v];
        const Vec3 wo = I.viewDir(P);
        Vec3 N = I.normals[v];
        const int material = I.scene.shapes[I.vertShape[v]].material;
        if (glm::dot(N, wo) < 0.f) {  // never zero: buildGeometry gave normal-less triangles their own
          N = -N;
        }
        I.lighting(P, N, N, wo, I.baseParams[material], I.vertD[v], I.vertS[v], c);
        I.vertC[v] = I.baseParams[material].kd * I.vertD[v] + I.vertS[v];
      }
    }
  });
  vcount.combine_each([&](const Counters& c) { I.pendingVertexCounters += c; });
  I.vertexMs = timer.seconds() * 1e3;
}

Rasterizer::~Rasterizer() = default;

void Rasterizer::setAov(RasterAov aov) { impl_->aov = aov; }
const RasterPassTimes& Rasterizer::lastPassTimes() const { return impl_->times; }
int Rasterizer::shadowMapCount() const { return int(impl_->shadowMaps.size()); }
std::size_t Rasterizer::triangleCount() const { return impl_->triShape.size(); }
std::uint64_t Rasterizer::degeneratePrimitives() const { return impl_->degenerate; }

bool Rasterizer::renderPass(std::uint64_t sampleIndex, Film& film, Counters& counters, const StopToken& stop) {
  if (stop.stopRequested()) return false;
  if (film.width() != impl_->camera.width() || film.height() != impl_->camera.height())
    throw Error("Rasterizer: the film size does not match the camera");
  if (impl_->arena) {
    bool ok = false;
    impl_->arena->execute([&] { ok = impl_->pass(sampleIndex, film, counters, stop); });
    return ok;
  }
  return impl_->pass(sampleIndex, film, counters, stop);
}

bool Rasterizer::Impl::pass(std::uint64_t sampleIndex, Film& film, Counters& counters, const StopToken& stop) {
  Impl& I = *this;
  counters.add(Counters::shadow_map_passes, I.pendingShadowPasses);
  I.pendingShadowPasses = 0;
  // The vertex stage ran once, in prepare(): nothing it computes depends on the pass (the jitter moves
  // the samples, not the vertices). Its counters (Gouraud shadow lookups) go to the first pass.
  counters += I.pendingVertexCounters;
  I.pendingVertexCounters = Counters{};
  times = RasterPassTimes{};
  times.vertexMs = I.vertexMs;
  const int S = I.core->samples();
  const Vec2 jitter = I.plan.has(Effect::Antialiasing) ? passJitter(sampleIndex, 1.f, I.scene.render.seed) : Vec2(0.f);

  Timer timer;
  GeometryInput in{I.clip.data(), I.indices.data(), I.triShape.size()};
  if (I.perspective) in.nearW = I.camera.desc().near, in.farW = I.camera.desc().far;
  in.vertices = I.clip.size();
  in.verticesUnchanged = true;  // prepare() projected them
  I.core->geometry(in, jitter, I.perspective, I.scene.render.cull_backfaces, counters);
  times.geometryMs = timer.seconds() * 1e3;
  I.core->ensureSlots();
  while (int(I.tileColor.size()) < I.core->slots()) I.tileColor.emplace_back(I.tileColorFloats(), 0.f);
  const Impl::TileResolve resolve{&I, &film, S, I.envRadiance};
  timer.reset();
  bool ok;
  // The lane shader covers untextured, untinted, opaque Gouraud radiance; everything else (textures,
  // vertex colours, cut-outs, other frequencies and AOVs) the general one.
  if (I.scene.render.shading == ShadingFrequency::Gouraud && I.aov == RasterAov::Radiance && !I.anyTexture() &&
      I.colors.empty() && !I.alphaTest.any()) {
    Impl::GouraudShader shader{resolve};
    ok = I.core->rasterize(shader, counters, &stop);
  } else {
    Impl::ColorShader shader{resolve, I.scene.render.shading, sampleIndex};
    ok = I.core->rasterize(shader, counters, &stop);
  }
  times.tilesMs = timer.seconds() * 1e3;
  times.rasterCpuMs = I.core->lastTileTimes().rasterMs;
  times.resolveCpuMs = I.core->lastTileTimes().resolveMs;
  return ok;
}

}  // namespace lucent
