#pragma once
// The GGX (Trowbridge-Reitz) pieces the BSDFs share, in the local shading frame (normal = +z). Internal
// to shading/ (Bsdf.cpp, Microfacet.cpp); isotropic, Smith's separable masking as glTF 2.0 appendix B.
#include "renderer/core/Math.h"

namespace lucent::ggx {

inline Vec3 reflectAbout(const Vec3& w, const Vec3& h) { return 2.f * glm::dot(w, h) * h - w; }

// Schlick's Fresnel weight (1 - cos)^5.
inline float schlickWeight(float cosTheta) {
  const float m = std::clamp(1.f - cosTheta, 0.f, 1.f);
  const float m2 = m * m;
  return m2 * m2 * m;
}

// D = alpha^2 / (pi ((alpha^2 - 1) cos^2 + 1)^2), written so that it is finite for any h.z: the
// denominator is >= pi alpha^4 > 0.
inline float D(float cosH, float alpha) {
  const float a2 = alpha * alpha;
  const float d = (a2 - 1.f) * cosH * cosH + 1.f;
  return a2 / (kPi * d * d);
}

// S = sqrt(cos^2 + alpha^2 sin^2), |cos| taken: with it G1 = 2 |cos| / (|cos| + S) and Smith's separable
// D G1 G1 / (4 |cos_o| |cos_i|) = D / ((|cos_i| + S_i) (|cos_o| + S_o)), both finite as the cosines go
// to zero.
inline float S(float cosTheta, float alpha) {
  const float c2 = cosTheta * cosTheta;
  return std::sqrt(std::max(0.f, c2 + alpha * alpha * (1.f - c2)));
}

inline float G1(float cosTheta, float alpha) {
  const float c = std::fabs(cosTheta);
  const float d = c + S(cosTheta, alpha);
  return d > 0.f ? 2.f * c / d : 0.f;
}

// Heitz 2018, "Sampling the GGX Distribution of Visible Normals" (isotropic alpha), wo.z > 0.
inline Vec3 sampleVisibleNormal(const Vec3& wo, float alpha, const Vec2& u) {
  const Vec3 vh = glm::normalize(Vec3(alpha * wo.x, alpha * wo.y, wo.z));
  const float lensq = vh.x * vh.x + vh.y * vh.y;
  const Vec3 t1 = lensq > 0.f ? Vec3(-vh.y, vh.x, 0.f) / std::sqrt(lensq) : Vec3(1.f, 0.f, 0.f);
  const Vec3 t2 = glm::cross(vh, t1);
  const float r = std::sqrt(u.x);
  const float phi = 2.f * kPi * u.y;
  const float p1 = r * std::cos(phi);
  float p2 = r * std::sin(phi);
  const float s = 0.5f * (1.f + vh.z);
  p2 = (1.f - s) * safeSqrt(1.f - p1 * p1) + s * p2;
  const Vec3 nh = p1 * t1 + p2 * t2 + safeSqrt(1.f - p1 * p1 - p2 * p2) * vh;
  return glm::normalize(Vec3(alpha * nh.x, alpha * nh.y, std::max(1e-7f, nh.z)));
}

// Density of sampleVisibleNormal's h, G1(wo) max(0, wo.h) D(h) / cos_o, for wo.z > 0.
inline float visibleNormalPdf(const Vec3& wo, const Vec3& h, float alpha) {
  const float oh = glm::dot(wo, h);
  if (!(oh > 0.f) || !(h.z > 0.f)) return 0.f;
  return 2.f * oh * D(h.z, alpha) / (wo.z + S(wo.z, alpha));
}

}  // namespace lucent::ggx
