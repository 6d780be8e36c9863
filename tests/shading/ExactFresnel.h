#pragma once
// The tests' own reference for the dielectric Fresnel term, in double and apart from the renderer's
// float fresnelDielectric: the exact unpolarized reflectance (Born & Wolf), c = cos of the incident
// angle from outside, eta = n_inside / n_outside; and its shape (F(c) - f0) / (1 - f0), f0 = F(1)
// unless given.
#include <cmath>

namespace lucent::test {

inline double fresnelExact(double c, double eta) {
  const double s2t = (1 - c * c) / (eta * eta);
  if (s2t >= 1) return 1.0;
  const double ct = std::sqrt(1 - s2t);
  const double rs = (c - eta * ct) / (c + eta * ct), rp = (eta * c - ct) / (eta * c + ct);
  return 0.5 * (rs * rs + rp * rp);
}
inline double fresnelShape(double c, double eta, double f0) { return (fresnelExact(c, eta) - f0) / (1 - f0); }
inline double fresnelShape(double c, double eta) { return fresnelShape(c, eta, fresnelExact(1, eta)); }

}  // namespace lucent::test
