#pragma once
// SceneDesc builders for tests and benchmarks that must not depend on the JSON parser: analytic scenes
// and a Cornell box in code.
#include <cmath>
#include <string>
#include <vector>

#include "renderer/scene/SceneDesc.h"

namespace lucent::test {

inline int addMaterial(SceneDesc& s, MaterialDesc m) {
  if (m.name.empty()) {
    m.name = std::to_string(s.materials.size());
    m.name.insert(m.name.begin(), 'm');  // (not "m" + s: GCC 12 -Wrestrict false positive)
  }
  s.materials.push_back(std::move(m));
  return static_cast<int>(s.materials.size()) - 1;
}

inline MaterialDesc diffuse(Color albedo, Color emission = Color(0.f)) {
  MaterialDesc m;
  m.type = MaterialType::Diffuse;
  m.albedo.value = albedo;
  m.emission = emission;
  return m;
}

inline MaterialDesc mirror(Color albedo) {
  MaterialDesc m;
  m.type = MaterialType::Mirror;
  m.albedo.value = albedo;
  return m;
}

// Quad p0, p0+a, p0+a+b, p0+b as two counter-clockwise triangles (normal = a x b).
inline void addQuad(SceneDesc& s, Vec3 p0, Vec3 a, Vec3 b, int material) {
  ShapeDesc sh;
  sh.type = ShapeType::Mesh;
  sh.mesh.positions = {p0, p0 + a, p0 + a + b, p0 + b};
  sh.mesh.indices = {0, 1, 2, 0, 2, 3};
  sh.material = material;
  sh.pointer = "/shapes/" + std::to_string(s.shapes.size());
  s.shapes.push_back(std::move(sh));
}

inline void addSphere(SceneDesc& s, Vec3 c, float r, int material) {
  ShapeDesc sh;
  sh.type = ShapeType::Sphere;
  sh.center = c;
  sh.radius = r;
  sh.material = material;
  sh.pointer = "/shapes/" + std::to_string(s.shapes.size());
  s.shapes.push_back(std::move(sh));
}

// An axis-aligned box of size (w, h, d) standing on y = 0, rotated by `degrees` about +y around its
// centre (cx, cz): 12 outward-facing triangles.
inline void addBox(SceneDesc& s, float cx, float cz, Vec3 size, float degrees, int material) {
  const float c = std::cos(degrees * kPi / 180.f), sn = std::sin(degrees * kPi / 180.f);
  auto P = [&](float x, float y, float z) {
    x = (x - 0.5f) * size.x, z = (z - 0.5f) * size.z, y *= size.y;
    return Vec3(cx + c * x + sn * z, y, cz - sn * x + c * z);
  };
  ShapeDesc sh;
  sh.type = ShapeType::Mesh;
  for (int i = 0; i < 8; ++i) sh.mesh.positions.push_back(P(float(i & 1), float((i >> 1) & 1), float((i >> 2) & 1)));
  // Faces (counter-clockwise seen from outside).
  const std::uint32_t f[6][4] = {{0, 4, 6, 2}, {1, 3, 7, 5}, {0, 1, 5, 4}, {2, 6, 7, 3}, {0, 2, 3, 1}, {4, 5, 7, 6}};
  for (auto& q : f) {
    sh.mesh.indices.insert(sh.mesh.indices.end(), {q[0], q[1], q[2], q[0], q[2], q[3]});
  }
  sh.material = material;
  sh.pointer = "/shapes/" + std::to_string(s.shapes.size());
  s.shapes.push_back(std::move(sh));
}

// The classic Cornell box (two boxes, a square area light under the ceiling) in a 2 x 2 x 2 room.
inline SceneDesc cornellBox(int width = 256, int height = 256, int spp = 64) {
  SceneDesc s;
  s.film = {width, height};
  s.camera.type = CameraType::Perspective;
  s.camera.position = {0, 1, 3.9f};
  s.camera.look_at = {0, 1, 0};
  s.camera.up = {0, 1, 0};
  s.camera.fov_y = 39.3f;
  s.render.spp = spp;
  s.render.max_depth = 8;
  const int white = addMaterial(s, diffuse({0.73f, 0.73f, 0.73f}));
  const int red = addMaterial(s, diffuse({0.63f, 0.065f, 0.05f}));
  const int green = addMaterial(s, diffuse({0.14f, 0.45f, 0.091f}));
  const int lamp = addMaterial(s, diffuse({0.78f, 0.78f, 0.78f}, {17.f, 12.f, 4.f}));
  addQuad(s, {-1, 0, 1}, {2, 0, 0}, {0, 0, -2}, white);   // floor, normal +y
  addQuad(s, {-1, 2, -1}, {2, 0, 0}, {0, 0, 2}, white);   // ceiling, closed
  addQuad(s, {-1, 0, -1}, {2, 0, 0}, {0, 2, 0}, white);   // back wall, normal +z
  addQuad(s, {-1, 0, 1}, {0, 0, -2}, {0, 2, 0}, red);     // left wall, normal +x
  addQuad(s, {1, 0, -1}, {0, 0, 2}, {0, 2, 0}, green);    // right wall, normal -x
  // A one-sided lamp (CONTRACT §2) just under the ceiling, emitting down (counter-clockwise normal -y), as
  // in the classic box: 1/555 of the room's height below it.
  const float lx0 = -0.24f, lx1 = 0.23f, lz0 = -0.19f, lz1 = 0.19f;
  addQuad(s, {lx0, 2.f - 2.f / 555.f, lz0}, {lx1 - lx0, 0, 0}, {0, 0, lz1 - lz0}, lamp);
  addBox(s, -0.33f, -0.28f, {0.6f, 1.2f, 0.6f}, 17.f, white);  // tall box
  addBox(s, 0.35f, 0.3f, {0.6f, 0.6f, 0.6f}, -17.f, white);    // short box
  return s;
}

}  // namespace lucent::test
