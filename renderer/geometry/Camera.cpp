#include "renderer/geometry/Camera.h"

#include <algorithm>
#include <cmath>
#include <limits>

namespace lucent {

namespace {

// An up vector that is not parallel to `forward`. The parser rejects a parallel `up`; this keeps a
// camera built from a hand-made CameraDesc finite instead of NaN.
Vec3 safeUp(const Vec3& forward, const Vec3& up) {
  const float len = glm::length(up);
  if (len > 0.f && std::isfinite(len)) {
    const Vec3 u = up / len;
    if (glm::length(glm::cross(forward, u)) > 1e-6f) return u;
  }
  // The world axis least aligned with forward.
  const Vec3 a = glm::abs(forward);
  if (a.y <= a.x && a.y <= a.z) return {0, 1, 0};
  if (a.z <= a.x) return {0, 0, 1};
  return {1, 0, 0};
}

}  // namespace

Camera::Camera(const CameraDesc& desc, int width, int height) : desc_(desc), width_(width), height_(height) {
  Vec3 f = desc.look_at - desc.position;
  const float flen = glm::length(f);
  forward_ = (flen > 0.f && std::isfinite(flen)) ? f / flen : Vec3(0, 0, -1);
  const Vec3 up = safeUp(forward_, desc.up);
  right_ = glm::normalize(glm::cross(forward_, up));
  upv_ = glm::cross(right_, forward_);
  aspect_ = height > 0 ? static_cast<float>(width) / static_cast<float>(height) : 1.f;
  tanHalfY_ = std::tan(glm::radians(desc.fov_y) * 0.5f);

  // View: rows are the camera axes (right, up, -forward), so the camera looks down its local -z.
  view_ = Mat4(1.f);
  view_[0][0] = right_.x, view_[1][0] = right_.y, view_[2][0] = right_.z;
  view_[0][1] = upv_.x, view_[1][1] = upv_.y, view_[2][1] = upv_.z;
  view_[0][2] = -forward_.x, view_[1][2] = -forward_.y, view_[2][2] = -forward_.z;
  view_[3][0] = -glm::dot(right_, desc.position);
  view_[3][1] = -glm::dot(upv_, desc.position);
  view_[3][2] = glm::dot(forward_, desc.position);

  const double n = desc.near, fa = desc.far;
  if (desc.type == CameraType::Perspective) {
    // M_persp->ortho squeezes the frustum into the box [l,r]x[b,t]x[-f,-n] (camera z of the near and
    // far planes are zn = -n, zf = -f): (x, y, z, 1) -> (zn x, zn y, (zn + zf) z - zn zf, z). M_ortho
    // then maps that box to [-1,1]^3 with z = -n -> -1 and z = -f -> +1. The product has w = z < 0 in
    // front of the camera; multiplying the whole matrix by -1 (the same projective map) gives w = -z > 0
    // and is then exactly the OpenGL matrix (glm::perspectiveRH_NO), which the tests check.
    const double t = n * std::tan(glm::radians(static_cast<double>(desc.fov_y)) * 0.5), r = t * aspect_;
    const double zn = -n, zf = -fa;
    glm::dmat4 p2o(0.0);
    p2o[0][0] = zn;
    p2o[1][1] = zn;
    p2o[2][2] = zn + zf;
    p2o[3][2] = -zn * zf;
    p2o[2][3] = 1.0;
    glm::dmat4 ortho(1.0);
    ortho[0][0] = 1.0 / r;  // [-r, r] -> [-1, 1]
    ortho[1][1] = 1.0 / t;
    ortho[2][2] = 2.0 / (zf - zn);  // zn -> -1, zf -> +1
    ortho[3][2] = -(zf + zn) / (zf - zn);
    proj_ = Mat4(-(ortho * p2o));
  } else {
    const double t = desc.height * 0.5, r = t * aspect_;
    glm::dmat4 ortho(1.0);
    ortho[0][0] = 1.0 / r;
    ortho[1][1] = 1.0 / t;
    ortho[2][2] = -2.0 / (fa - n);
    ortho[3][2] = -(fa + n) / (fa - n);
    proj_ = Mat4(ortho);
  }
}

Ray Camera::generateRay(float px, float py) const {
  // Film position to [-1, 1] with +y up (row 0 is the top of the image).
  const float sx = 2.f * px / static_cast<float>(width_) - 1.f;
  const float sy = 1.f - 2.f * py / static_cast<float>(height_);
  Ray ray;
  if (desc_.type == CameraType::Perspective) {
    const Vec3 d = forward_ + (sx * tanHalfY_ * aspect_) * right_ + (sy * tanHalfY_) * upv_;
    const float len = glm::length(d);
    ray.o = desc_.position;
    ray.d = d / len;
    // The near/far planes are planes of constant view depth, as in raster: divide by cos to the axis.
    // Only planes the scene asked for: a default (absolute) near would clip a millimetre-sized scene.
    // The eye is on no surface, so 0 needs no offset.
    ray.tmin = desc_.near_given ? desc_.near * len : 0.f;
    ray.tmax = desc_.far_given ? desc_.far * len : kInfinity;
  } else {
    const float halfH = desc_.height * 0.5f;
    ray.o = desc_.position + (sx * halfH * aspect_) * right_ + (sy * halfH) * upv_;
    ray.d = forward_;
    ray.tmin = desc_.near_given ? desc_.near : 0.f;
    ray.tmax = desc_.far_given ? desc_.far : kInfinity;
  }
  return ray;
}

void fitDepthRange(CameraDesc& c, const std::vector<ShapeDesc>& shapes) {
  if (c.near_given && c.far_given) return;
  const glm::dvec3 pos(c.position);
  glm::dvec3 f = glm::dvec3(c.look_at) - pos;
  const double flen = glm::length(f);
  f = (flen > 0.0 && std::isfinite(flen)) ? f / flen : glm::dvec3(0, 0, -1);
  double zmin = std::numeric_limits<double>::infinity(), zmax = -zmin;
  for (const ShapeDesc& s : shapes) {
    if (s.type == ShapeType::Sphere) {
      const double z = glm::dot(glm::dvec3(s.center) - pos, f);
      zmin = std::min(zmin, z - double(s.radius));
      zmax = std::max(zmax, z + double(s.radius));
    }
    for (const Vec3& p : s.mesh.positions) {
      const double z = glm::dot(glm::dvec3(p) - pos, f);
      zmin = std::min(zmin, z);
      zmax = std::max(zmax, z);
    }
  }
  if (!(zmax > 0.0) || !std::isfinite(zmax)) return;  // nothing in front of the camera: keep the defaults
  // Margins well above float rounding of the depths; with the camera inside the bounds (zmin <= 0) the
  // near plane sits at a millionth of the depth range, far below anything a pixel resolves.
  const double far = zmax * (1.0 + 1e-3);
  const double near = std::max(zmin * (1.0 - 1e-3), zmax * 1e-6);
  if (!c.far_given) c.far = float(c.near_given ? std::max(far, double(c.near) * 2.0) : far);
  // A given far nearer than the scene: the near plane still has to lie in front of it.
  if (!c.near_given) c.near = float(near < double(c.far) ? near : double(c.far) * 1e-6);
}

}  // namespace lucent
