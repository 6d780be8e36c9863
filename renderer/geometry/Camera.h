#pragma once
// One camera for every mode: primary rays for trace, view/projection matrices for raster, built from
// the same CameraDesc so the modes see the same image (camera looks down its local -z; row 0 is top).
#include <vector>

#include "renderer/core/Math.h"
#include "renderer/geometry/Ray.h"
#include "renderer/scene/SceneDesc.h"

namespace lucent {

class Camera {
public:
  Camera(const CameraDesc& desc, int width, int height);

  // Ray through film position (px, py) in pixels: (0,0) is the top-left corner of the image,
  // (width, height) the bottom-right; pixel (x, y) covers [x, x+1) x [y, y+1).
  Ray generateRay(float px, float py) const;

  // World -> camera (right-handed, camera looks down -z).
  const Mat4& view() const { return view_; }
  // Camera -> clip: perspective as M_ortho * M_persp->ortho (OpenGL clip conventions, z in [-w, w]),
  // or orthographic from the view box.
  const Mat4& projection() const { return proj_; }
  const CameraDesc& desc() const { return desc_; }
  int width() const { return width_; }
  int height() const { return height_; }
  Vec3 position() const { return desc_.position; }
  Vec3 forward() const { return forward_; }

private:
  CameraDesc desc_;
  int width_, height_;
  Vec3 forward_, right_, upv_;
  float tanHalfY_ = 0.f, aspect_ = 1.f;
  Mat4 view_{1.f}, proj_{1.f};
};

// Default near/far for a camera whose document gave neither (or one): the view-depth range of the scene's
// shapes with a small margin, so that the raster clip planes enclose every shape at any unit scale (the
// depth buffer's relative precision is the same at every magnitude). Leaves given planes alone.
void fitDepthRange(CameraDesc& camera, const std::vector<ShapeDesc>& shapes);

}  // namespace lucent
