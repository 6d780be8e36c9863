// The effect planner: which of the CONTRACT §4 effects a job can show. Every skip below is provably
// irrelevant to the image (beyond noise): each rule states the property of the scene that makes the
// effect contribute exactly nothing, and the reason string says it in words for --stats and the job
// status. When in doubt an effect stays on: a plan may waste work, never change the picture.
#include <algorithm>
#include <cmath>
#include <string>

#include "renderer/render/Render.h"

namespace lucent {

namespace {

// What the materials, shapes and lights of a scene can do, independent of the mode.
struct SceneFacts {
  bool dielectric = false;          // refraction: a dielectric, or a microfacet with transmission
  bool specularReflection = false;  // mirror, dielectric, microfacet (or its clear coat) with roughness 0
  bool glossy = false;              // phong with ks > 0, microfacet (or its clear coat) with roughness > 0
  bool clearcoat = false;           // a microfacet with a clear coat
  bool textures = false;
  bool alphaTest = false;           // a cut-out or transparent (alpha MASK / BLEND) material
  bool allBlack = true;             // no used material reflects or transmits any light
  bool environment = false;
  bool areaLights = false;          // an emissive shape
  bool deltaLights = false;         // a point, spot or directional light
  bool shadowingLight = false;      // a light (or any emitter) whose light can be blocked
  bool lightRadius = false;         // a point/spot/directional light with radius > 0 (raster PCSS)
  // Geometry: can any shape block a ray between two points of the scene's surfaces and a light?
  bool canOcclude = true;
  std::string noOcclusionReason;
};

bool isBlackConstant(const ColorDesc& c) { return !c.isTexture() && !(maxComponent(c.value) > 0.f); }

// A material that reflects and transmits nothing: its surfaces show emission only, so no light arriving
// at them (direct or indirect) can reach the camera. Textures count as not black (their texels are
// not inspected); a dielectric always reflects.
bool isBlack(const MaterialDesc& m) {
  switch (m.type) {
    case MaterialType::Diffuse:
    case MaterialType::Mirror: return isBlackConstant(m.albedo);
    case MaterialType::Phong: return isBlackConstant(m.kd) && !(maxComponent(m.ks) > 0.f);
    // Schlick's Fresnel F0 + (1 - F0)(1 - cos)^5 reflects at grazing angles even with F0 = 0, and a
    // dielectric always reflects: never black.
    case MaterialType::Microfacet:
    case MaterialType::Dielectric: return false;
  }
  return false;
}

// A single planar mesh cannot shadow itself: a shadow ray leaves the plane on the side of the light
// and never returns to it; a light in the plane itself gives cos = 0. Checked on every vertex,
// relative to the mesh's extent, in double.
bool isPlanar(const TriangleMesh& mesh) {
  if (mesh.positions.empty()) return true;
  DVec3 lo(mesh.positions[0]), hi(mesh.positions[0]);
  for (const Vec3& p : mesh.positions) {
    if (!std::isfinite(p.x) || !std::isfinite(p.y) || !std::isfinite(p.z)) return false;
    lo = glm::min(lo, DVec3(p)), hi = glm::max(hi, DVec3(p));
  }
  const double extent = glm::length(hi - lo);
  if (!(extent > 0.0)) return true;  // one point: nothing to occlude
  // The plane of the triangle with the largest area (the most reliable normal).
  DVec3 n(0.0), origin(0.0);
  double best = 0.0;
  for (std::size_t t = 0; t < mesh.triangleCount(); ++t) {
    const DVec3 a(mesh.positions[mesh.indices[3 * t]]), b(mesh.positions[mesh.indices[3 * t + 1]]),
        c(mesh.positions[mesh.indices[3 * t + 2]]);
    const DVec3 cr = glm::cross(b - a, c - a);
    const double area2 = glm::dot(cr, cr);
    if (area2 > best) best = area2, n = cr, origin = a;
  }
  if (!(best > 0.0)) return true;  // every triangle is degenerate: no surface at all
  n /= std::sqrt(best);
  // 1e-6 of the extent: well above float rounding of the vertices, far below any visible bend.
  const double tol = 1e-6 * extent;
  for (const Vec3& p : mesh.positions)
    if (std::abs(glm::dot(DVec3(p) - origin, n)) > tol) return false;
  return true;
}

// Every camera ray starts outside the sphere (perspective: at the eye; orthographic: anywhere on the
// view rectangle). Seen from outside, only the outer side of a convex shape is ever shaded, and from a
// point there every direction with cos > 0 leaves the shape for good.
bool cameraOutsideSphere(const CameraDesc& cam, const FilmDesc& film, const ShapeDesc& s) {
  double reach = 0.0;
  if (cam.type == CameraType::Orthographic) {
    const double aspect = film.height > 0 ? double(film.width) / double(film.height) : 1.0;
    reach = 0.5 * double(cam.height) * std::sqrt(1.0 + aspect * aspect);
  }
  const double dist = glm::length(DVec3(cam.position) - DVec3(s.center));
  const double r = double(s.radius);
  return dist > (r + reach) * (1.0 + 1e-3);  // a relative margin: any unit scale
}

SceneFacts inspect(const SceneDesc& scene) {
  SceneFacts f;
  std::vector<bool> used(scene.materials.size(), false);
  for (const ShapeDesc& s : scene.shapes)
    if (s.material >= 0 && static_cast<std::size_t>(s.material) < used.size()) used[s.material] = true;
  for (std::size_t i = 0; i < scene.materials.size(); ++i) {
    if (!used[i]) continue;  // a material no shape uses cannot show any effect
    const MaterialDesc& m = scene.materials[i];
    switch (m.type) {
      case MaterialType::Dielectric: f.dielectric = f.specularReflection = true; break;
      case MaterialType::Mirror: f.specularReflection = true; break;
      case MaterialType::Microfacet:
        // Roughness 0 is the smooth (delta) lobe; any other roughness a glossy one.
        (m.roughness <= 0.f ? f.specularReflection : f.glossy) = true;
        // Transmission refracts through the (rough or smooth) glass lobe; a full metal has none.
        if (m.transmission > 0.f && m.metallic < 1.f) f.dielectric = true;
        if (m.clearcoat > 0.f) {
          f.clearcoat = true;
          (m.clearcoat_roughness <= 0.f ? f.specularReflection : f.glossy) = true;
        }
        break;
      case MaterialType::Phong:
        if (maxComponent(m.ks) > 0.f) f.glossy = true;
        break;
      case MaterialType::Diffuse: break;
    }
    if (m.albedo.isTexture() || m.kd.isTexture() || m.isTextured() || (m.isAlphaTested() && m.alpha.isTexture()))
      f.textures = true;
    if (m.isAlphaTested()) f.alphaTest = true;
    if (!isBlack(m)) f.allBlack = false;
    if (m.isEmissive()) f.areaLights = f.shadowingLight = true;  // emitters always cast shadows
  }
  for (const LightDesc& l : scene.lights) {
    if (l.type == LightType::Environment) {
      if (maxComponent(l.radiance) > 0.f) f.environment = true;
      else continue;  // a black environment lights nothing
    } else {
      const Color power = l.type == LightType::Directional ? l.irradiance : l.intensity;  // point, spot: I
      if (!(maxComponent(power) > 0.f)) continue;
      f.deltaLights = true;
      if (l.radius > 0.f && l.shadows) f.lightRadius = true;
    }
    if (l.shadows) f.shadowingLight = true;
  }

  if (scene.shapes.empty()) {
    f.canOcclude = false;
    f.noOcclusionReason = "the scene has no shape";
  } else if (scene.shapes.size() == 1) {
    const ShapeDesc& s = scene.shapes[0];
    if (s.type == ShapeType::Sphere && cameraOutsideSphere(scene.camera, scene.film, s)) {
      f.canOcclude = false;
      f.noOcclusionReason = "one sphere, seen from outside: a convex shape cannot shadow itself";
    } else if (s.type == ShapeType::Mesh && isPlanar(s.mesh)) {
      f.canOcclude = false;
      f.noOcclusionReason = "one planar mesh: a plane cannot shadow itself";
    }
  }
  return f;
}

void skip(Plan& p, Effect e, std::string reason) {
  if (!p.enabled[static_cast<int>(e)]) return;  // the first (most specific) reason wins
  p.enabled[static_cast<int>(e)] = false;
  p.skipped.push_back({e, std::move(reason)});
}

}  // namespace

Plan plan(const SceneDesc& scene, const RenderSettings& settings) {
  const SceneFacts f = inspect(scene);
  Plan p;
  for (bool& e : p.enabled) e = true;

  const bool anyLight = f.deltaLights || f.environment || f.areaLights;
  // Light can reach a surface and then the camera only if something is lit and something reflects.
  const bool lit = anyLight && !f.allBlack;
  const bool shadows = lit && f.shadowingLight && f.canOcclude;
  const bool indirect = lit && settings.max_depth > 1;

  // mode auto: the rasterizer renders exactly what needs no global light transport; anything that
  // does (light bouncing between surfaces, mirror/glass paths, an area light's soft shadows, an
  // environment that surfaces can occlude) needs the path tracer. Decided on the automatic plan's
  // facts in both plan modes, so that `--plan full` renders the same mode for comparison.
  if (settings.mode == RenderMode::Auto) {
    std::string why;
    if (indirect)
      why = "indirect light (max_depth " + std::to_string(settings.max_depth) + ")";
    else if (f.dielectric)
      why = "the scene refracts (dielectric material or transmission)";
    else if (f.specularReflection)
      why = "the scene has specular reflections (mirror or smooth microfacet)";
    else if (f.areaLights && shadows)
      why = "area lights cast soft shadows";
    else if (f.environment && shadows)
      why = "the environment light can be occluded";
    p.mode = why.empty() ? RenderMode::Raster : RenderMode::Path;
    p.mode_reason = why.empty() ? "raster: no global effect (no indirect light, reflection, refraction or "
                                  "area-light soft shadow)"
                                : "path: " + why;
  } else {
    p.mode = settings.mode;
  }
  if (settings.plan == PlanMode::Full) return p;
  const bool raster = p.mode == RenderMode::Raster;

  if (scene.shapes.empty()) skip(p, Effect::DirectLighting, "the scene has no shape to light");
  else if (!anyLight) skip(p, Effect::DirectLighting, "the scene has no light or emissive shape");
  else if (f.allBlack) skip(p, Effect::DirectLighting, "every material is black: surfaces show their emission only");

  if (scene.shapes.empty()) skip(p, Effect::Shadows, "the scene has no shape");
  else if (!anyLight) skip(p, Effect::Shadows, "the scene has no light to cast shadows");
  else if (f.allBlack) skip(p, Effect::Shadows, "every material is black: nothing lit to shadow");
  else if (!f.shadowingLight) skip(p, Effect::Shadows, "every light has shadows: false and no shape is emissive");
  else if (!f.canOcclude) skip(p, Effect::Shadows, f.noOcclusionReason);

  if (settings.max_depth <= 1) skip(p, Effect::Indirect, "max_depth is 1");
  else if (p.mode == RenderMode::Whitted) skip(p, Effect::Indirect, "whitted traces no diffuse interreflection");
  else if (raster) skip(p, Effect::Indirect, "the rasterizer shades local lighting only (no bounce between surfaces)");
  else if (scene.shapes.empty()) skip(p, Effect::Indirect, "the scene has no shape");
  else if (!anyLight) skip(p, Effect::Indirect, "the scene has no light or emissive shape");
  else if (f.allBlack) skip(p, Effect::Indirect, "every material is black: no light bounces");

  if (!f.specularReflection) skip(p, Effect::SpecularReflection, "no mirror, dielectric, smooth microfacet or smooth clear coat");
  if (!f.dielectric) skip(p, Effect::Refraction, "no dielectric material and no microfacet with transmission");
  if (!f.clearcoat) skip(p, Effect::Clearcoat, "no microfacet material with a clear coat");
  if (!f.glossy)
    skip(p, Effect::Glossy, "no glossy material (microfacet or clear coat with roughness > 0, phong with ks > 0)");
  if (!f.textures) skip(p, Effect::Textures, "no textured material");
  if (!f.environment) skip(p, Effect::Environment, "no environment light (or a black one)");
  if (!f.areaLights) skip(p, Effect::AreaLights, "no emissive shape");
  // Opaque scenes do no alpha work: no Embree filter function is installed and no fragment is tested.
  if (!f.alphaTest) skip(p, Effect::AlphaTest, "no cut-out or transparent material (alpha MASK / BLEND, MTL d / map_d)");

  // One sample per pixel is all the job renders (spp is a cap for every stop condition).
  if (raster) {
    if (settings.msaa <= 1 && settings.spp <= 1) skip(p, Effect::Antialiasing, "msaa 1 and a single pass");
  } else if (settings.spp <= 1) {
    skip(p, Effect::Antialiasing, "a single sample per pixel");
  }

  if (!raster) skip(p, Effect::ShadowMaps, "only the rasterizer uses shadow maps");
  else if (!p.has(Effect::Shadows)) skip(p, Effect::ShadowMaps, "no shadows to render (shadows skipped)");

  if (!p.has(Effect::Shadows)) skip(p, Effect::SoftShadows, "no shadows (shadows skipped)");
  else if (raster && !f.lightRadius && !f.areaLights)
    skip(p, Effect::SoftShadows, "no shadowing light with radius > 0 and no emissive shape");
  else if (!raster && !f.areaLights)
    skip(p, Effect::SoftShadows, "no emissive shape (point, spot and directional lights are delta lights here)");
  return p;
}

}  // namespace lucent
