#pragma once
// Bezier curves of any degree (Farin, "Curves and Surfaces for CAGD"). Templated on the point type
// (Vec3, DVec3, Vec2, double, ...) and the parameter type so tests can run the same code in double.
// Control points P_0..P_n define a curve of degree n; an empty control polygon is a caller error.
#include <cstddef>
#include <utility>
#include <vector>

#include "renderer/core/Error.h"
#include "renderer/core/Math.h"

namespace lucent::bezier {

// Scalar type of a point type: float for Vec3, double for DVec3 or double.
template <typename P>
struct ScalarOf {
  using type = P;
};
template <glm::length_t L, typename T, glm::qualifier Q>
struct ScalarOf<glm::vec<L, T, Q>> {
  using type = T;
};
template <typename P>
using Scalar = typename ScalarOf<P>::type;

// de Casteljau: repeated linear interpolation, numerically stable for t in [0, 1]. O(n^2).
template <typename P, typename T>
P evaluate(const std::vector<P>& cp, T t) {
  if (cp.empty()) throw Error("bezier: no control points");
  std::vector<P> w(cp);
  for (std::size_t r = 1; r < w.size(); ++r)
    for (std::size_t i = 0; i + r < w.size(); ++i) w[i] = w[i] * (T(1) - t) + w[i + 1] * t;
  return w[0];
}

// Binomial coefficient C(n, k) in double (exact up to n ~ 50).
double binomial(int n, int k);

// Bernstein form sum_i C(n,i) t^i (1-t)^(n-i) P_i: the reference the tests compare de Casteljau to.
template <typename P, typename T>
P evaluateBernstein(const std::vector<P>& cp, T t) {
  if (cp.empty()) throw Error("bezier: no control points");
  const int n = int(cp.size()) - 1;
  P sum = cp[0] * T(0);
  for (int i = 0; i <= n; ++i) {
    T b = T(binomial(n, i));
    for (int k = 0; k < i; ++k) b *= t;
    for (int k = 0; k < n - i; ++k) b *= (T(1) - t);
    sum = sum + cp[std::size_t(i)] * b;
  }
  return sum;
}

// Exact split at t: the left curve covers [0, t], the right [t, 1], both of the same degree; their
// control points are the two sides of the de Casteljau triangle.
template <typename P, typename T>
std::pair<std::vector<P>, std::vector<P>> split(const std::vector<P>& cp, T t) {
  if (cp.empty()) throw Error("bezier: no control points");
  const std::size_t m = cp.size();
  std::vector<P> w(cp), left(m), right(m);
  left[0] = w[0];
  right[m - 1] = w[m - 1];
  for (std::size_t r = 1; r < m; ++r) {
    for (std::size_t i = 0; i + r < m; ++i) w[i] = w[i] * (T(1) - t) + w[i + 1] * t;
    left[r] = w[0];
    right[m - 1 - r] = w[m - 1 - r];
  }
  return {std::move(left), std::move(right)};
}

// Hodograph: the derivative of a degree-n curve is the degree-(n-1) curve with control points
// n (P_{i+1} - P_i). A single point (degree 0) has derivative zero (one zero control point).
template <typename P>
std::vector<P> derivative(const std::vector<P>& cp) {
  if (cp.empty()) throw Error("bezier: no control points");
  if (cp.size() == 1) return {cp[0] * Scalar<P>(0)};
  const auto n = Scalar<P>(cp.size() - 1);
  std::vector<P> d(cp.size() - 1);
  for (std::size_t i = 0; i + 1 < cp.size(); ++i) d[i] = (cp[i + 1] - cp[i]) * n;
  return d;
}

// Unit tangent at t, robust where the first derivative vanishes (repeated end control points, cusps):
// falls back to the first non-vanishing higher derivative, which gives the limit direction of the
// tangent there. Returns zero only if the curve is a single point.
Vec3 tangent(const std::vector<Vec3>& cp, float t);

}  // namespace lucent::bezier
