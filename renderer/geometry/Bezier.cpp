#include "renderer/geometry/Bezier.h"

#include <cmath>

namespace lucent::bezier {

double binomial(int n, int k) {
  if (k < 0 || k > n) return 0.0;
  k = std::min(k, n - k);
  double c = 1.0;
  for (int i = 1; i <= k; ++i) c = c * double(n - k + i) / double(i);  // exact: every partial product is an integer
  return std::round(c);
}

Vec3 tangent(const std::vector<Vec3>& cp, float t) {
  if (cp.empty()) throw Error("bezier: no control points");
  // Scale of the control polygon, so "vanishing" is relative and unit-independent.
  float extent = 0.f;
  for (const Vec3& p : cp) extent = std::max(extent, maxComponent(glm::abs(p - cp[0])));
  if (!(extent > 0.f)) return Vec3(0.f);
  std::vector<Vec3> d = cp;
  float sign = 1.f;
  for (std::size_t order = 1; order < cp.size(); ++order) {
    d = derivative(d);
    const Vec3 v = evaluate(d, t);
    // At t = 1 a vanishing first derivative is approached from below: the second-derivative direction
    // must be negated (Taylor: C'(1 - h) ~ -h C''(1)). At t = 0 or in the interior the sign is +.
    const float len = glm::length(v);
    if (len > 1e-6f * extent * float(order)) return sign * v / len;
    if (t >= 1.f) sign = -sign;
  }
  return Vec3(0.f);
}

}  // namespace lucent::bezier
