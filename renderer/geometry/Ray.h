#pragma once
#include "renderer/core/Math.h"

namespace lucent {

struct Ray {
  Vec3 o{0.f};
  Vec3 d{0.f, 0.f, -1.f};
  float tmin = 0.f;
  float tmax = kInfinity;
  Vec3 at(float t) const { return o + t * d; }
};

}  // namespace lucent
