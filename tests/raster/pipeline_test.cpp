// The whole raster mode through lucent::Rasterizer: radiometry against analytic answers, near clipping
// of a plane behind the camera, shadow maps (acne, sphere shadow vs a ray-cast mask), counters and the
// plan, determinism across thread counts.
#include <catch2/catch.hpp>

#include <tbb/task_arena.h>

#include <cmath>
#include <memory>

#include "renderer/geometry/Camera.h"
#include "renderer/raster/Rasterizer.h"
#include "renderer/raster/SamplePattern.h"

using namespace lucent;

namespace {

Plan fullPlan() {
  Plan p;
  for (bool& e : p.enabled) e = true;
  p.mode = RenderMode::Raster;
  return p;
}

// A square in the plane y = h, half size s, facing +y, with uvs.
ShapeDesc floorQuad(float s, float h, int material = 0) {
  ShapeDesc sh;
  sh.type = ShapeType::Mesh;
  sh.mesh.positions = {{-s, h, -s}, {s, h, -s}, {s, h, s}, {-s, h, s}};
  sh.mesh.normals = {{0, 1, 0}, {0, 1, 0}, {0, 1, 0}, {0, 1, 0}};
  sh.mesh.uvs = {{0, 0}, {1, 0}, {1, 1}, {0, 1}};
  sh.mesh.indices = {0, 2, 1, 0, 3, 2};
  sh.material = material;
  return sh;
}

MaterialDesc diffuse(float rho) {
  MaterialDesc m;

  m.type = MaterialType::Diffuse;
  m.albedo.value = Color(rho);
  return m;
}

struct Rendered {
  Film film;
  Counters counters;              // of the passes
  std::uint64_t degenerate = 0;   // Rasterizer::degeneratePrimitives(): once per job, at build
};

Rendered render(const SceneDesc& scene, int passes, RasterAov aov = RasterAov::Radiance, Plan plan = fullPlan()) {
  Camera camera(scene.camera, scene.film.width, scene.film.height);
  MaterialSet materials(scene);
  Rasterizer r(scene, camera, materials, plan);
  r.setAov(aov);
  Rendered out{Film(scene.film.width, scene.film.height), {}};
  StopToken stop;
  for (int i = 0; i < passes; ++i) REQUIRE(r.renderPass(std::uint64_t(i), out.film, out.counters, stop));
  out.degenerate = r.degeneratePrimitives();
  return out;
}

// A raster-mode scene of the given film size, seen from `eye` towards `at`.
SceneDesc rasterScene(int width, int height, Vec3 eye, Vec3 at, float fovY, float nearZ) {
  SceneDesc scene;
  scene.film = {width, height};
  scene.camera.position = eye;
  scene.camera.look_at = at;
  scene.camera.fov_y = fovY;
  scene.camera.near = nearZ;
  scene.render.mode = RenderMode::Raster;
  return scene;
}

// Ray-plane y = h: distance or -1.
float hitPlane(const Ray& ray, float h) {
  if (!(std::abs(ray.d.y) > 0.f)) return -1.f;
  const float t = (h - ray.o.y) / ray.d.y;
  return t > 0.f ? t : -1.f;
}

}  // namespace

TEST_CASE("raster_point_light_analytic: Phong shading equals rho I cos / (pi r^2) within 1%", "[raster][radiometry]") {
  for (int msaa : {1, 4}) {
    for (int passes : {1, 8}) {
      for (CameraType type : {CameraType::Perspective, CameraType::Orthographic}) {
        SceneDesc scene;
        scene.film = {96, 72};
        scene.camera.type = type;
        scene.camera.position = {0.4f, 2.5f, 3.f};
        scene.camera.look_at = {0, 0, 0};
        scene.camera.fov_y = 50.f;
        scene.camera.height = 4.f;
        scene.render.mode = RenderMode::Raster;
        scene.render.msaa = msaa;
        scene.render.shading = ShadingFrequency::Phong;
        scene.materials.push_back(diffuse(0.6f));
        scene.shapes.push_back(floorQuad(20.f, 0.f));
        LightDesc l;
        l.type = LightType::Point;
        l.position = {0.3f, 1.2f, -0.4f};
        l.intensity = {5.f, 3.f, 1.f};
        l.shadows = false;
        scene.lights.push_back(l);
        const Rendered r = render(scene, passes);
        const Camera cam(scene.camera, scene.film.width, scene.film.height);
        double maxRel = 0;
        int checked = 0, worstX = -1, worstY = -1;
        for (int y = 0; y < scene.film.height; ++y)
          for (int x = 0; x < scene.film.width; ++x) {
            // The analytic radiance at each pass's shading point (the pixel centre moved by that
            // pass's jitter), averaged like the film averages the passes.
            Color exact(0.f);
            for (int k = 0; k < passes; ++k) {
              const Vec2 j = raster::passJitter(std::uint64_t(k), 1.f);
              const Ray ray = cam.generateRay(x + 0.5f + j.x, y + 0.5f + j.y);
              const float t = hitPlane(ray, 0.f);
              REQUIRE(t > 0.f);
              const Vec3 P = ray.o + t * ray.d, d = l.position - P;
              const float r2 = glm::dot(d, d), cosT = d.y / std::sqrt(r2);
              exact += 0.6f * l.intensity * cosT / (kPi * r2);
            }
            exact /= float(passes);
            const Color got = r.film.mean(x, y);
            for (int c = 0; c < 3; ++c) {
              const double e = std::abs(double(got[c]) / exact[c] - 1.0);
              if (e > maxRel) maxRel = e, worstX = x, worstY = y;
            }
            ++checked;
          }
        INFO((type == CameraType::Perspective ? "perspective" : "orthographic")
             << " msaa " << msaa << " passes " << passes << ": max relative error " << maxRel << " at " << worstX << ","
             << worstY);
        CHECK(maxRel < 0.01);
        CHECK(r.counters[Counters::fragments] >= std::uint64_t(checked) * passes);
      }
    }
  }
}

TEST_CASE("raster_near_clip_plane_behind_camera: a plane extending behind the eye", "[raster][clip]") {
  SceneDesc scene = rasterScene(128, 96, {0, 1, 0}, {0, 0.6f, -3}, 70.f, 0.01f);
  scene.camera.far = 10000.f;
  scene.materials.push_back(diffuse(0.5f));
  scene.shapes.push_back(floorQuad(3000.f, 0.f));  // far behind the camera in every direction
  LightDesc l;
  l.type = LightType::Directional;
  l.direction = glm::normalize(Vec3(0.3f, -1.f, 0.2f));
  l.irradiance = Color(2.f);
  l.shadows = false;
  scene.lights.push_back(l);
  LightDesc env;
  env.type = LightType::Environment;
  env.radiance = Color(0.1f, 0.2f, 0.3f);
  scene.lights.push_back(env);
  const Rendered r = render(scene, 1);
  const Camera cam(scene.camera, scene.film.width, scene.film.height);
  const float cosT = -l.direction.y;
  const Color floorL = 0.5f * (Color(2.f) * cosT + env.radiance * kPi) / kPi;  // rho/pi (E cos + pi L_env)
  int bad = 0, floorPx = 0, skyPx = 0, nonFinite = 0;
  for (int y = 0; y < scene.film.height; ++y)
    for (int x = 0; x < scene.film.width; ++x) {
      const Ray ray = cam.generateRay(x + 0.5f, y + 0.5f);
      const float t = hitPlane(ray, 0.f);
      const Color got = r.film.mean(x, y);
      if (!isFinite(got)) ++nonFinite;
      Vec3 P = ray.o + t * ray.d;
      if (t > 0.f && t < 200.f) {
        ++floorPx;
        bad += glm::length(got - floorL) > 0.01f * glm::length(floorL);
      } else if (t < 0.f) {
        ++skyPx;
        bad += glm::length(got - env.radiance) > 1e-4f;
      }
      (void)P;
    }
  INFO("floor pixels " << floorPx << " sky pixels " << skyPx);
  CHECK(nonFinite == 0);
  CHECK(bad == 0);
  CHECK(floorPx > 1000);
  CHECK(skyPx > 1000);
  CHECK(r.counters[Counters::triangles_clipped] >= 1);
}

TEST_CASE("shadow_map_no_acne: a lit plane is unshadowed at light elevations 0..80 degrees", "[raster][shadow]") {
  for (float elev : {0.f, 2.f, 5.f, 10.f, 20.f, 30.f, 45.f, 60.f, 80.f}) {
    for (bool point : {false, true}) {
      SceneDesc scene;
      scene.film = {96, 96};
      scene.camera.position = {0, 6, 6};
      scene.camera.look_at = {0, 0, 0};
      scene.render.mode = RenderMode::Raster;
      scene.render.shadow_map_size = 512;
      scene.materials.push_back(diffuse(0.5f));
      scene.shapes.push_back(floorQuad(4.f, 0.f));
      const float e = glm::radians(elev);
      const Vec3 toLight(std::cos(e) * 0.8f, std::sin(e), std::cos(e) * 0.6f);
      LightDesc l;
      if (point) {
        l.type = LightType::Point;
        l.position = toLight * 10.f + Vec3(0, 1e-3f, 0);
        l.intensity = Color(100.f);
      } else {
        l.type = LightType::Directional;
        l.direction = -toLight;
        l.irradiance = Color(1.f);
      }
      scene.lights.push_back(l);
      const Rendered r = render(scene, 1, RasterAov::ShadowVisibility);
      const Camera cam(scene.camera, scene.film.width, scene.film.height);
      int shadowed = 0, plane = 0;
      for (int y = 0; y < scene.film.height; ++y)
        for (int x = 0; x < scene.film.width; ++x) {
          const Ray ray = cam.generateRay(x + 0.5f, y + 0.5f);
          const float t = hitPlane(ray, 0.f);
          const Vec3 P = ray.o + t * ray.d;
          if (t < 0.f || std::abs(P.x) > 3.95f || std::abs(P.z) > 3.95f) continue;
          ++plane;
          shadowed += r.film.mean(x, y).x < 1.f;
        }
      INFO("elevation " << elev << (point ? " point" : " directional") << ": " << shadowed << " of " << plane);
      CHECK(plane > 1000);
      CHECK(shadowed == 0);
      CHECK(r.counters[Counters::shadow_map_passes] == (point ? 6u : 1u));
    }
  }
}

TEST_CASE("shadow_map_sphere_iou: a sphere's shadow matches a ray-cast mask (IoU >= 0.95)", "[raster][shadow]") {
  for (bool point : {false, true}) {
    SceneDesc scene;
    scene.film = {128, 128};
    scene.camera.position = {0, 5, 2.5f};
    scene.camera.look_at = {0, 0, 0};
    scene.render.mode = RenderMode::Raster;
    scene.render.shadow_map_size = 1024;
    scene.materials.push_back(diffuse(0.5f));
    scene.shapes.push_back(floorQuad(4.f, 0.f));
    ShapeDesc sphere;
    sphere.type = ShapeType::Sphere;
    sphere.center = {0.2f, 0.8f, 0.1f};
    sphere.radius = 0.5f;
    scene.shapes.push_back(sphere);
    LightDesc l;
    const Vec3 toLight = glm::normalize(Vec3(0.5f, 1.f, 0.3f));
    if (point) {
      l.type = LightType::Point;
      l.position = sphere.center + toLight * 3.f;
      l.intensity = Color(10.f);
    } else {
      l.type = LightType::Directional;
      l.direction = -toLight;
      l.irradiance = Color(1.f);
    }
    scene.lights.push_back(l);
    const Rendered r = render(scene, 1, RasterAov::ShadowVisibility);
    const Camera cam(scene.camera, scene.film.width, scene.film.height);
    auto hitsSphere = [&](const Vec3& o, const Vec3& d, float tmax) {
      const Vec3 oc = o - sphere.center;
      const float b = glm::dot(oc, d), c = glm::dot(oc, oc) - sphere.radius * sphere.radius;
      const float disc = b * b - c;
      if (disc < 0.f) return false;
      const float t = -b - std::sqrt(disc);
      return t > 1e-4f && t < tmax;
    };
    int inter = 0, uni = 0;
    for (int y = 0; y < scene.film.height; ++y)
      for (int x = 0; x < scene.film.width; ++x) {
        const Ray ray = cam.generateRay(x + 0.5f, y + 0.5f);
        const float t = hitPlane(ray, 0.f);
        if (t < 0.f || hitsSphere(ray.o, ray.d, t)) continue;  // the sphere itself, or the sky
        const Vec3 P = ray.o + t * ray.d;
        if (std::abs(P.x) > 3.9f || std::abs(P.z) > 3.9f) continue;
        const Vec3 wl = point ? glm::normalize(l.position - P) : toLight;
        const float dl = point ? glm::length(l.position - P) : 1e30f;
        const bool exact = hitsSphere(P, wl, dl);
        const bool got = r.film.mean(x, y).x < 0.5f;
        inter += exact && got;
        uni += exact || got;
      }
    const double iou = uni ? double(inter) / uni : 0.0;
    INFO((point ? "point" : "directional") << " light: IoU " << iou << " (union " << uni << ")");
    CHECK(uni > 300);
    CHECK(iou >= 0.95);
  }
}

TEST_CASE("raster_counters_and_plan: no shadow maps when the plan skips them", "[raster][plan]") {
  SceneDesc scene;
  scene.film = {64, 64};
  scene.camera.position = {0, 3, 3};
  scene.camera.look_at = {0, 0, 0};
  scene.render.mode = RenderMode::Raster;
  scene.render.cull_backfaces = true;
  scene.render.shadow_map_size = 256;
  scene.materials.push_back(diffuse(0.5f));
  scene.shapes.push_back(floorQuad(2.f, 0.f));
  ShapeDesc sphere;
  sphere.type = ShapeType::Sphere;
  sphere.center = {0, 0.5f, 0};
  sphere.radius = 0.4f;
  scene.shapes.push_back(sphere);
  LightDesc l;
  l.type = LightType::Point;
  l.position = {1, 3, 1};
  l.intensity = Color(10.f);
  scene.lights.push_back(l);
  Plan noMaps = fullPlan();
  noMaps.enabled[int(Effect::ShadowMaps)] = false;
  const Rendered a = render(scene, 2, RasterAov::Radiance, noMaps);
  CHECK(a.counters[Counters::shadow_map_passes] == 0);
  CHECK(a.counters[Counters::shadow_map_lookups] == 0);
  const Rendered b = render(scene, 2);
  CHECK(b.counters[Counters::shadow_map_passes] == 6);
  CHECK(b.counters[Counters::shadow_map_lookups] > 0);
  CHECK(b.counters[Counters::fragments] > 0);
  CHECK(b.counters[Counters::triangles_rasterized] > 0);
  // Back faces of the sphere are culled (about half its triangles).
  CHECK(b.counters[Counters::triangles_culled] > 100);
}

TEST_CASE("raster_deterministic: the same pass gives the same film with 1 or 2 threads", "[raster][determinism]") {
  SceneDesc scene;
  scene.film = {150, 110};
  scene.camera.position = {0, 3, 3};
  scene.camera.look_at = {0, 0.3f, 0};
  scene.render.mode = RenderMode::Raster;
  scene.render.msaa = 4;
  scene.render.shadow_map_size = 256;
  scene.materials.push_back(diffuse(0.7f));
  scene.shapes.push_back(floorQuad(2.f, 0.f));
  ShapeDesc sphere;
  sphere.type = ShapeType::Sphere;
  sphere.center = {0, 0.5f, 0};
  sphere.radius = 0.4f;
  scene.shapes.push_back(sphere);
  LightDesc l;
  l.type = LightType::Point;
  l.position = {1, 3, 1};
  l.intensity = Color(10.f);
  l.radius = 0.2f;
  scene.lights.push_back(l);
  Rendered one, two;
  tbb::task_arena(1).execute([&] { one = render(scene, 3); });
  tbb::task_arena(2).execute([&] { two = render(scene, 3); });
  int diff = 0;
  for (int y = 0; y < scene.film.height; ++y)
    for (int x = 0; x < scene.film.width; ++x) diff += one.film.pixel(x, y).sum != two.film.pixel(x, y).sum;
  CHECK(diff == 0);
  CHECK(one.counters.v == two.counters.v);
  // render.threads: the rasterizer's own arena of that size, same image.
  scene.render.threads = 1;
  const Rendered own = render(scene, 3);
  int diffOwn = 0;
  for (int y = 0; y < scene.film.height; ++y)
    for (int x = 0; x < scene.film.width; ++x) diffOwn += own.film.pixel(x, y).sum != two.film.pixel(x, y).sum;
  CHECK(diffOwn == 0);
}

TEST_CASE("raster_trilinear_checker_grazing: far away a checker averages to the mean grey, no moire",
          "[raster][texture]") {
  SceneDesc scene;
  scene.film = {160, 120};
  scene.camera.position = {0, 0.5f, 0};
  scene.camera.look_at = {0, 0.35f, -4};  // grazing: the horizon is in view
  scene.camera.fov_y = 40.f;
  scene.render.mode = RenderMode::Raster;
  MaterialDesc m;

  m.albedo.kind = ColorDesc::Kind::Checker;
  m.albedo.checker_scale = 400.f;  // 400 cells across 200 units: cells of 0.5
  m.albedo.checker_a = Color(0.1f);
  m.albedo.checker_b = Color(0.9f);
  m.albedo.filter = TextureFilter::Trilinear;
  scene.materials.push_back(m);
  scene.shapes.push_back(floorQuad(100.f, 0.f));
  LightDesc env;  // ambient only: radiance = kd(uv) * L_env exactly
  env.type = LightType::Environment;
  env.radiance = Color(1.f);
  scene.lights.push_back(env);
  const Rendered r = render(scene, 1);
  const Camera cam(scene.camera, scene.film.width, scene.film.height);
  int far = 0, farBad = 0, nearDark = 0, nearBright = 0;
  double farWorst = 0;
  for (int y = 0; y < scene.film.height; ++y)
    for (int x = 0; x < scene.film.width; ++x) {
      const Ray ray = cam.generateRay(x + 0.5f, y + 0.5f);
      const float t = hitPlane(ray, 0.f);
      if (t < 0.f) continue;
      const float v = r.film.mean(x, y).x;
      if (t > 40.f && t < 90.f) {  // footprints of many cells
        ++far;
        farWorst = std::max(farWorst, double(std::abs(v - 0.5f)));
        farBad += std::abs(v - 0.5f) > 0.08f;
      } else if (t < 3.f) {
        nearDark += v < 0.2f;
        nearBright += v > 0.8f;
      }
    }
  INFO("far pixels " << far << ", worst |L - 0.5| " << farWorst << "; near dark " << nearDark << " bright "
                     << nearBright);
  CHECK(far > 100);
  CHECK(farBad == 0);
  CHECK(nearDark > 100);  // the checker is resolved up close
  CHECK(nearBright > 100);
  CHECK(r.counters[Counters::texture_samples] > 0);
  // Derivatives explode towards the horizon (and are zero where a quad has no valid helper): finite.
  CHECK(r.counters[Counters::nan_samples] == 0);
}

TEST_CASE("raster_shading_frequencies: Gouraud on a fine grid, flat per triangle", "[raster][shading]") {
  SceneDesc scene;
  scene.film = {96, 72};
  scene.camera.position = {0.4f, 2.5f, 3.f};
  scene.camera.look_at = {0, 0, 0};
  scene.camera.fov_y = 50.f;
  scene.render.mode = RenderMode::Raster;
  scene.materials.push_back(diffuse(0.6f));
  // A 96x96 grid over [-6, 6]^2 at y = 0.
  ShapeDesc grid;
  const int N = 96;
  for (int j = 0; j <= N; ++j)
    for (int i = 0; i <= N; ++i) {
      grid.mesh.positions.push_back({-6.f + 12.f * i / N, 0.f, -6.f + 12.f * j / N});
      grid.mesh.normals.push_back({0, 1, 0});
    }
  for (int j = 0; j < N; ++j)
    for (int i = 0; i < N; ++i) {
      const std::uint32_t a = j * (N + 1) + i, b = a + 1, c = a + N + 1, d = c + 1;
      grid.mesh.indices.insert(grid.mesh.indices.end(), {a, c, b, b, c, d});
    }
  scene.shapes.push_back(grid);
  LightDesc l;
  l.type = LightType::Point;
  l.position = {0.3f, 1.2f, -0.4f};
  l.intensity = Color(5.f);
  l.shadows = false;
  scene.lights.push_back(l);
  const Camera cam(scene.camera, scene.film.width, scene.film.height);
  auto exactAt = [&](int x, int y, bool& onGrid) {
    const Ray ray = cam.generateRay(x + 0.5f, y + 0.5f);
    const float t = hitPlane(ray, 0.f);
    const Vec3 P = ray.o + t * ray.d, d = l.position - P;
    onGrid = t > 0.f && std::abs(P.x) < 5.9f && std::abs(P.z) < 5.9f;
    const float r2 = glm::dot(d, d);
    return 0.6f * 5.f * (d.y / std::sqrt(r2)) / (kPi * r2);
  };
  scene.render.shading = ShadingFrequency::Gouraud;
  const Rendered g = render(scene, 1);
  double worst = 0;
  int n = 0;
  for (int y = 0; y < scene.film.height; ++y)
    for (int x = 0; x < scene.film.width; ++x) {
      bool on = false;
      const float e = exactAt(x, y, on);
      if (!on) continue;
      ++n;
      worst = std::max(worst, double(std::abs(g.film.mean(x, y).x / e - 1.f)));
    }
  INFO("Gouraud on a 96x96 grid: worst relative error " << worst << " over " << n << " pixels");
  CHECK(n > 3000);
  CHECK(worst < 0.02);  // vertex lighting interpolated across cells of 1/8 unit

  // Flat on the two-triangle quad: exactly two distinct values.
  scene.shapes[0] = floorQuad(20.f, 0.f);
  scene.render.shading = ShadingFrequency::Flat;
  const Rendered f = render(scene, 1);
  std::vector<float> values;
  for (int y = 0; y < scene.film.height; ++y)
    for (int x = 0; x < scene.film.width; ++x) {
      const float v = f.film.mean(x, y).x;
      if (std::find(values.begin(), values.end(), v) == values.end()) values.push_back(v);
    }
  CHECK(values.size() == 2);
}

TEST_CASE("raster_gouraud_clipped: vertex colours interpolated through near-clipped triangles, both windings",
          "[raster][shading][clip]") {
  // A floor reaching behind the eye: its triangles are cut by the near plane, so the Gouraud colour of a
  // pixel goes through the clipped vertices' barycentric rows. Lit by a point light (the four corner
  // colours differ) and the environment; each pixel must be the world-space barycentric interpolation of
  // the corner colours at the point its centre sees, for either winding (setup swaps one of them) and at
  // MSAA 1 and 4.
  SceneDesc scene = rasterScene(96, 72, {0.2f, 1.f, 0.5f}, {0, 0.2f, -3}, 80.f, 0.05f);
  scene.render.shading = ShadingFrequency::Gouraud;
  scene.render.cull_backfaces = false;
  scene.materials.push_back(diffuse(0.7f));
  scene.shapes.push_back(floorQuad(4.f, 0.f));
  LightDesc l;
  l.type = LightType::Point;
  l.position = {1.5f, 0.9f, -3.f};
  l.intensity = Color(6.f, 4.f, 2.f);
  l.shadows = false;
  scene.lights.push_back(l);
  LightDesc env;
  env.type = LightType::Environment;
  env.radiance = Color(0.05f);
  scene.lights.push_back(env);
  const std::vector<Vec3>& V = scene.shapes[0].mesh.positions;
  auto vertexColor = [&](const Vec3& P) {
    const Vec3 d = l.position - P;
    const float r2 = glm::dot(d, d);
    return 0.7f * (env.radiance + l.intensity * (d.y / std::sqrt(r2)) / (kPi * r2));
  };
  const Camera cam(scene.camera, scene.film.width, scene.film.height);
  // The triangle (0 or 1 of the quad, as floorQuad splits it along the 0-2 diagonal) a ray hits, and the
  // point; -1 off the quad.
  auto hit = [&](float px, float py, Vec3& P) {
    const Ray ray = cam.generateRay(px, py);
    const float t = hitPlane(ray, 0.f);
    if (!(t > 0.f)) return -1;
    P = ray.o + t * ray.d;
    if (std::abs(P.x) > 3.9f || std::abs(P.z) > 3.9f) return -1;
    return P.x - P.z > 0.f ? 0 : 1;  // the diagonal from (-4, -4) to (4, 4)
  };
  for (const bool reversed : {false, true}) {
    for (const int msaa : {1, 4}) {
      scene.render.msaa = msaa;
      scene.shapes[0].mesh.indices = reversed ? std::vector<std::uint32_t>{0, 1, 2, 0, 2, 3}
                                              : std::vector<std::uint32_t>{0, 2, 1, 0, 3, 2};
      const Rendered r = render(scene, 1);
      CHECK(r.counters[Counters::triangles_clipped] >= 1);
      double worst = 0;
      int n = 0;
      for (int y = 0; y < scene.film.height; ++y)
        for (int x = 0; x < scene.film.width; ++x) {
          Vec3 P, Q;
          const int tri = hit(x + 0.5f, y + 0.5f, P);
          if (tri < 0) continue;
          // Away from the diagonal and the quad's border: every sample of the pixel is in that triangle.
          bool inside = true;
          for (int c = 0; c < 4; ++c) inside &= hit(x + float(c & 1), y + float(c >> 1), Q) == tri;
          if (!inside) continue;
          const Vec3 a = V[0], b = tri == 0 ? V[1] : V[2], c = tri == 0 ? V[2] : V[3];
          // Barycentrics in the plane y = 0 (x, z), in double.
          const double det = double(b.x - a.x) * (c.z - a.z) - double(c.x - a.x) * (b.z - a.z);
          const double wb = (double(P.x - a.x) * (c.z - a.z) - double(c.x - a.x) * (P.z - a.z)) / det;
          const double wc = (double(b.x - a.x) * (P.z - a.z) - double(P.x - a.x) * (b.z - a.z)) / det;
          const Color want = float(1.0 - wb - wc) * vertexColor(a) + float(wb) * vertexColor(b) + float(wc) * vertexColor(c);
          const Color got = r.film.mean(x, y);
          for (int k = 0; k < 3; ++k) worst = std::max(worst, std::abs(double(got[k]) / want[k] - 1.0));
          ++n;
        }
      INFO("reversed " << reversed << " msaa " << msaa << ": worst relative error " << worst << " over " << n << " pixels");
      CHECK(n > 2500);
      CHECK(worst < 2e-3);
    }
  }
}

TEST_CASE("raster_area_light_exact: a quad emitter's irradiance matches numerical integration", "[raster][area]") {
  SceneDesc scene;
  scene.film = {64, 64};
  scene.camera.position = {0.2f, 3.f, 2.f};
  scene.camera.look_at = {0, 0, 0};
  scene.render.mode = RenderMode::Raster;
  scene.materials.push_back(diffuse(0.5f));
  MaterialDesc lamp = diffuse(0.f);
  lamp.emission = Color(4.f);
  scene.materials.push_back(lamp);
  scene.shapes.push_back(floorQuad(3.f, 0.f));
  // A 0.6 x 0.6 emitter at height 0.5, tilted a little: close enough that its size matters.
  ShapeDesc e;
  e.mesh.positions = {{-0.3f, 0.5f, -0.3f}, {0.3f, 0.55f, -0.3f}, {0.3f, 0.55f, 0.3f}, {-0.3f, 0.5f, 0.3f}};
  e.mesh.indices = {0, 1, 2, 0, 2, 3};
  e.material = 1;
  scene.shapes.push_back(e);
  Plan noShadows = fullPlan();
  noShadows.enabled[int(Effect::ShadowMaps)] = false;  // the emitter casts no shadow on the floor anyway
  const Rendered r = render(scene, 1, RasterAov::Radiance, noShadows);
  const Camera cam(scene.camera, scene.film.width, scene.film.height);
  double worst = 0;
  int checked = 0;
  for (int y = 2; y < scene.film.height; y += 6)
    for (int x = 2; x < scene.film.width; x += 6) {
      const Ray ray = cam.generateRay(x + 0.5f, y + 0.5f);
      const float t = hitPlane(ray, 0.f);
      if (t < 0.f) continue;
      const Vec3 P = ray.o + t * ray.d;
      if (std::abs(P.x) > 2.9f || std::abs(P.z) > 2.9f) continue;
      // Seen through the emitter? Skip (the pixel shows the emission).
      bool behindLamp = false;
      {
        const float tl = (0.5f - ray.o.y) / ray.d.y;
        const Vec3 Q = ray.o + tl * ray.d;
        behindLamp = std::abs(Q.x) < 0.35f && std::abs(Q.z) < 0.35f;
      }
      if (behindLamp) continue;
      // Midpoint rule over 200 x 200 cells of the bilinear (planar) emitter.
      const Vec3 a = e.mesh.positions[0], b = e.mesh.positions[1], d = e.mesh.positions[3];
      const Vec3 eu = b - a, ev = d - a, n = glm::normalize(glm::cross(eu, ev));
      const double dA = glm::length(glm::cross(eu, ev)) / (200.0 * 200.0);
      double E = 0;
      for (int j = 0; j < 200; ++j)
        for (int i = 0; i < 200; ++i) {
          const Vec3 q = a + eu * ((i + 0.5f) / 200.f) + ev * ((j + 0.5f) / 200.f);
          const Vec3 w = q - P;
          const double r2 = glm::dot(w, w);
          const double cosR = w.y / std::sqrt(r2), cosL = std::abs(glm::dot(n, w)) / std::sqrt(r2);
          if (cosR > 0) E += 4.0 * cosR * cosL / r2 * dA;
        }
      const double exact = 0.5 * E / M_PI;
      const double got = r.film.mean(x, y).x;
      worst = std::max(worst, std::abs(got / exact - 1.0));
      ++checked;
    }
  INFO("checked " << checked << " pixels, worst relative error " << worst);
  CHECK(checked > 40);
  CHECK(worst < 0.01);
}

// Without the build-time filter (geometry/Degenerate.h) the NaN vertex reaches clipping and setup, the
// degenerate triangles are counted per fragment quad and per pass (0 for the zero-area ones, which make
// no fragment) instead of once, and the NaN-centre sphere tessellates into NaN vertices.
TEST_CASE("raster_degenerate_input: empty scene, NaN and zero-area triangles, zero-radius sphere", "[raster][robust]") {
  SceneDesc scene;
  scene.film = {40, 30};
  scene.camera.position = {0, 1, 3};
  scene.camera.look_at = {0, 0, 0};
  scene.render.mode = RenderMode::Raster;
  scene.render.msaa = 16;
  scene.materials.push_back(diffuse(0.5f));
  LightDesc env;
  env.type = LightType::Environment;
  env.radiance = Color(0.25f, 0.5f, 0.75f);
  scene.lights.push_back(env);
  {
    const Rendered r = render(scene, 2);  // nothing but the background
    for (int y = 0; y < scene.film.height; ++y)
      for (int x = 0; x < scene.film.width; ++x) REQUIRE(r.film.mean(x, y) == env.radiance);
    CHECK(r.degenerate == 0);
  }
  LightDesc l;
  l.position = {0, 2, 2};
  l.intensity = Color(3.f);
  scene.lights.push_back(l);
  SceneDesc clean = scene;
  ShapeDesc proper;
  proper.mesh.positions = {{-1, -1, 0}, {1, -1, 0}, {0, 1, 0}};
  proper.mesh.indices = {0, 1, 2};
  clean.shapes.push_back(proper);

  ShapeDesc bad;
  const float nan = std::numeric_limits<float>::quiet_NaN();
  bad.mesh.positions = {{0, 0, 0}, {1, 0, 0}, {nan, 0, 0}, {2, 0, 0}, {3, 0, 0}, {-1, -1, 0}, {1, -1, 0}, {0, 1, 0},
                        {-1, -1, 0}, {1, 1, 0}};
  bad.mesh.indices = {0, 1, 2,    // a NaN vertex
                      0, 3, 4,    // collinear
                      8, 9, 0,    // collinear through the origin: (-1,-1,0), (1,1,0), (0,0,0)
                      0, 0, 1,    // repeated index
                      5, 6, 7};   // a proper triangle, drawn
  scene.shapes.push_back(bad);
  ShapeDesc dot;
  dot.type = ShapeType::Sphere;
  dot.radius = 0.f;
  scene.shapes.push_back(dot);
  ShapeDesc nanDot = dot;
  nanDot.center = {nan, 0, 0};
  nanDot.radius = 1.f;
  scene.shapes.push_back(nanDot);
  const Rendered r = render(scene, 3);
  const Rendered ref = render(clean, 3);
  int finite = 0, lit = 0;
  for (int y = 0; y < scene.film.height; ++y)
    for (int x = 0; x < scene.film.width; ++x) {
      finite += isFinite(r.film.mean(x, y));
      lit += r.film.mean(x, y) != env.radiance;
      CHECK(r.film.mean(x, y) == ref.film.mean(x, y));  // the degenerates draw nothing
    }
  CHECK(finite == scene.film.width * scene.film.height);
  CHECK(lit > 0);  // the proper triangle
  CHECK(r.counters[Counters::nan_samples] == 0);
  CHECK(r.counters[Counters::fragments] == ref.counters[Counters::fragments]);  // no fragment from a degenerate
  CHECK(r.degenerate == 4 + 2);  // once per job: 4 triangles, 2 spheres, however many passes
  CHECK(r.counters[Counters::degenerate_primitives] == 0);  // never per pass
}
