// Camera clip planes at any unit scale: fitted near/far for raster, no default clipping for rays.
#include <catch2/catch.hpp>

#include "renderer/geometry/Camera.h"

using namespace lucent;

namespace {
std::vector<ShapeDesc> sphereAt(Vec3 c, float r) {
  ShapeDesc s;
  s.type = ShapeType::Sphere;
  s.center = c;
  s.radius = r;
  return {s};
}
}  // namespace

TEST_CASE("camera: near/far fitted to the scene's depth range at any scale", "[camera][scale]") {
  for (float scale : {1e-4f, 1.f, 1e4f}) {
    CameraDesc c;
    c.position = Vec3(0.f);
    c.look_at = Vec3(0, 0, -1);
    fitDepthRange(c, sphereAt(Vec3(0, 0, -10) * scale, 1.f * scale));
    INFO("scale " << scale);
    CHECK(c.near == Approx(9.f * scale * 0.999f).epsilon(1e-5));
    CHECK(c.far == Approx(11.f * scale * 1.001f).epsilon(1e-5));
    CHECK(!c.near_given);
    // Camera inside the bounds: near is a millionth of the depth range, far still encloses everything.
    CameraDesc inside;
    fitDepthRange(inside, sphereAt(Vec3(0.f), 5.f * scale));
    CHECK(inside.far == Approx(5.f * scale * 1.001f).epsilon(1e-5));
    CHECK(inside.near == Approx(inside.far / 1.001f * 1e-6f).epsilon(1e-4));
  }
  // Given planes are kept; a scene with nothing in front keeps the defaults.
  CameraDesc given;
  given.near = 0.5f, given.far = 7.f, given.near_given = given.far_given = true;
  fitDepthRange(given, sphereAt(Vec3(0, 0, -100), 1.f));
  CHECK(given.near == 0.5f);
  CHECK(given.far == 7.f);
  CameraDesc behind;
  fitDepthRange(behind, sphereAt(Vec3(0, 0, 100), 1.f));
  CHECK(behind.near == CameraDesc{}.near);
  CHECK(behind.far == CameraDesc{}.far);
}

TEST_CASE("camera: rays clip only at planes the document gave", "[camera][scale]") {
  CameraDesc d;
  d.near = 0.01f;  // the old absolute default: must not become the ray's tmin
  d.far = 100.f;
  const Camera free(d, 16, 16);
  const Ray r = free.generateRay(3.f, 5.f);
  CHECK(r.tmin == 0.f);
  CHECK(std::isinf(r.tmax));
  d.near_given = d.far_given = true;
  const Camera clipped(d, 16, 16);
  const Ray c = clipped.generateRay(3.f, 5.f);
  const float cosAxis = glm::dot(c.d, Vec3(0, 0, -1));
  CHECK(c.tmin * cosAxis == Approx(0.01f));  // planes of constant view depth
  CHECK(c.tmax * cosAxis == Approx(100.f));
  d.type = CameraType::Orthographic;
  d.near_given = d.far_given = false;
  const Ray o = Camera(d, 16, 16).generateRay(3.f, 5.f);
  CHECK(o.tmin == 0.f);
  CHECK(std::isinf(o.tmax));
}
