#include <catch2/catch.hpp>

#include "renderer/core/Rng.h"
#include "renderer/geometry/Frame.h"

using namespace lucent;

namespace {
float orthoError(const Frame& f) {
  float e = 0.f;
  e = std::max(e, std::abs(glm::length(f.s) - 1.f));
  e = std::max(e, std::abs(glm::length(f.t) - 1.f));
  e = std::max(e, std::abs(glm::dot(f.s, f.t)));
  e = std::max(e, std::abs(glm::dot(f.s, f.n)));
  e = std::max(e, std::abs(glm::dot(f.t, f.n)));
  e = std::max(e, glm::length(glm::cross(f.s, f.t) - f.n));  // right-handed
  return e;
}
}  // namespace

TEST_CASE("frame_orthonormal: axes give exact zeros", "[frame]") {
  const Vec3 axes[] = {{1, 0, 0}, {-1, 0, 0}, {0, 1, 0}, {0, -1, 0}, {0, 0, 1}, {0, 0, -1}, {0, 0, -0.f}};
  for (Vec3 n : axes) {
    if (n == Vec3(0.f)) continue;
    const Frame f = Frame::fromNormal(n);
    INFO(n.x << " " << n.y << " " << n.z);
    CHECK(orthoError(f) == 0.f);
    CHECK(glm::dot(f.s, f.t) == 0.f);
    CHECK(glm::dot(f.s, n) == 0.f);
    CHECK(glm::dot(f.t, n) == 0.f);
    const Vec3 v(0.3f, -0.4f, 0.5f);
    const Vec3 back = f.toWorld(f.toLocal(v));
    CHECK(glm::length(back - v) < 1e-7f);
  }
}

TEST_CASE("frame_orthonormal: Duff's bad vectors and 1000 random normals", "[frame]") {
  // Vectors near -z where Frisvad's original construction loses all precision (Duff et al. 2017).
  const Vec3 bad[] = {{0.00038527316f, 0.00038460016f, -0.99999988079f},
                      {-0.00019813581f, -0.00008946839f, -0.99999988079f},
                      {1e-8f, 0.f, -1.f},
                      {0.f, 1e-8f, 1.f}};
  for (Vec3 n : bad) {
    n = glm::normalize(n);
    CHECK(orthoError(Frame::fromNormal(n)) < 1e-6f);
  }
  Pcg32 rng(17);
  float worst = 0.f;
  for (int i = 0; i < 1000; ++i) {
    const float z = 1.f - 2.f * rng.uniform(), phi = 2.f * kPi * rng.uniform();
    const float r = std::sqrt(std::max(0.f, 1.f - z * z));
    const Vec3 n = glm::normalize(Vec3(r * std::cos(phi), r * std::sin(phi), z));
    worst = std::max(worst, orthoError(Frame::fromNormal(n)));
  }
  INFO("worst error " << worst);
  CHECK(worst < 1e-6f);
}
