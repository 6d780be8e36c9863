#pragma once
// Scenes of the raster benchmark, built in C++ (no parser needed): the benchmark sphere and a Cornell box.
#include <cmath>
#include <string>

#include "BenchMesh.h"
#include "renderer/scene/SceneDesc.h"

namespace lucent {

inline SceneDesc sphereScene(std::size_t tris, int size, int msaa) {
  const BenchMesh bm = makeBenchSphere(tris);
  SceneDesc s;
  s.film = {size, size};
  s.camera.position = {kBenchEye[0], kBenchEye[1], kBenchEye[2]};
  s.camera.look_at = {0, 0, 0};
  s.camera.fov_y = kBenchFov;
  s.camera.near = 0.1f;
  s.camera.far = 100.f;
  s.render.mode = RenderMode::Raster;
  s.render.msaa = msaa;
  s.render.shading = ShadingFrequency::Gouraud;
  MaterialDesc m;
  m.name = "grey";
  m.albedo.value = Color(0.8f);
  s.materials.push_back(m);
  ShapeDesc sh;
  sh.type = ShapeType::Mesh;
  for (std::size_t i = 0; i < bm.positions.size(); i += 3) {
    sh.mesh.positions.push_back({bm.positions[i], bm.positions[i + 1], bm.positions[i + 2]});
    sh.mesh.normals.push_back({bm.normals[i], bm.normals[i + 1], bm.normals[i + 2]});
  }
  sh.mesh.indices = bm.indices;
  s.shapes.push_back(std::move(sh));
  LightDesc l;
  l.type = LightType::Directional;
  l.direction = {kLightDir[0], kLightDir[1], kLightDir[2]};
  l.irradiance = Color(3.f);
  l.shadows = false;  // GL fixed function has no shadows
  s.lights.push_back(l);
  return s;
}

inline void addBox(SceneDesc& s, Vec3 lo, Vec3 hi, float rotY, int material) {
  ShapeDesc sh;
  sh.type = ShapeType::Mesh;
  const Vec3 c = 0.5f * (lo + hi);
  const float cs = std::cos(rotY), sn = std::sin(rotY);
  auto P = [&](float x, float y, float z) {
    const Vec3 d = Vec3(x, y, z) - c;
    return c + Vec3(cs * d.x + sn * d.z, d.y, -sn * d.x + cs * d.z);
  };
  const float X[2] = {lo.x, hi.x}, Y[2] = {lo.y, hi.y}, Z[2] = {lo.z, hi.z};
  for (int i = 0; i < 8; ++i) sh.mesh.positions.push_back(P(X[i & 1], Y[(i >> 1) & 1], Z[(i >> 2) & 1]));
  sh.mesh.indices = {0, 2, 3, 0, 3, 1, 4, 5, 7, 4, 7, 6, 0, 1, 5, 0, 5, 4,
                     2, 6, 7, 2, 7, 3, 0, 4, 6, 0, 6, 2, 1, 3, 7, 1, 7, 5};
  sh.material = material;
  s.shapes.push_back(std::move(sh));
}

inline void addQuad(SceneDesc& s, Vec3 a, Vec3 b, Vec3 c, Vec3 d, int material) {
  ShapeDesc sh;
  sh.type = ShapeType::Mesh;
  sh.mesh.positions = {a, b, c, d};
  sh.mesh.indices = {0, 1, 2, 0, 2, 3};
  sh.material = material;
  s.shapes.push_back(std::move(sh));
}

inline SceneDesc cornellBox(int msaa) {
  SceneDesc s;
  s.film = {512, 512};
  s.camera.position = {0, 1, 3.9f};
  s.camera.look_at = {0, 1, 0};
  s.camera.fov_y = 39.f;
  s.render.mode = RenderMode::Raster;
  s.render.msaa = msaa;
  s.render.shading = ShadingFrequency::Phong;
  auto mat = [&](Color c, Color e = Color(0.f)) {
    MaterialDesc m;
    static const char* names[] = {"white", "red", "green", "lamp"};
    m.name = names[s.materials.size() % 4];
    m.albedo.value = c;
    m.emission = e;
    s.materials.push_back(m);
    return int(s.materials.size()) - 1;
  };
  const int white = mat(Color(0.73f)), red = mat(Color(0.65f, 0.05f, 0.05f)), green = mat(Color(0.12f, 0.45f, 0.15f));
  const int lamp = mat(Color(0.f), Color(17.f, 12.f, 4.f));
  addQuad(s, {-1, 0, 1}, {1, 0, 1}, {1, 0, -1}, {-1, 0, -1}, white);    // floor
  addQuad(s, {-1, 2, -1}, {1, 2, -1}, {1, 2, 1}, {-1, 2, 1}, white);    // ceiling
  addQuad(s, {-1, 0, -1}, {1, 0, -1}, {1, 2, -1}, {-1, 2, -1}, white);  // back
  addQuad(s, {-1, 0, 1}, {-1, 0, -1}, {-1, 2, -1}, {-1, 2, 1}, red);    // left
  addQuad(s, {1, 0, -1}, {1, 0, 1}, {1, 2, 1}, {1, 2, -1}, green);      // right
  addQuad(s, {-0.25f, 1.98f, -0.25f}, {0.25f, 1.98f, -0.25f}, {0.25f, 1.98f, 0.25f}, {-0.25f, 1.98f, 0.25f}, lamp);
  addBox(s, {-0.65f, 0, -0.55f}, {-0.05f, 1.2f, 0.05f}, 0.3f, white);
  addBox(s, {0.05f, 0, -0.1f}, {0.65f, 0.6f, 0.5f}, -0.3f, white);
  return s;
}

}  // namespace lucent
