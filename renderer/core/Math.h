#pragma once
// Vector types (GLM) and the few constants and helpers every folder uses.
#include <glm/glm.hpp>

#include <algorithm>
#include <cmath>
#include <limits>

namespace lucent {

using Vec2 = glm::vec2;
using Vec3 = glm::vec3;
using Vec4 = glm::vec4;
using Mat4 = glm::mat4;
using Color = glm::vec3;  // linear RGB radiometric quantity
using DVec3 = glm::dvec3;

inline constexpr float kPi = 3.14159265358979323846f;
inline constexpr float kInvPi = 0.31830988618379067154f;
inline constexpr float kInv2Pi = 0.15915494309189533577f;
inline constexpr float kInv4Pi = 0.07957747154594766788f;
inline constexpr float kInfinity = std::numeric_limits<float>::infinity();
inline constexpr float kOneMinusEpsilon = 0x1.fffffep-1f;

inline bool isFinite(const Vec3& v) { return std::isfinite(v.x) && std::isfinite(v.y) && std::isfinite(v.z); }
// |v| per component through std::fabs (a sign-bit mask): glm::abs is written x >= 0 ? x : -x, which
// the compiler must keep as compares and selects (it differs from fabs on -0 and NaN), about four
// instructions a component in the trace kernels' hot paths. The two differ only in the sign of a zero
// or a NaN.
inline Vec3 absComponents(const Vec3& v) { return {std::fabs(v.x), std::fabs(v.y), std::fabs(v.z)}; }
inline float maxComponent(const Vec3& v) { return std::max(v.x, std::max(v.y, v.z)); }
inline float luminance(const Color& c) { return 0.2126f * c.x + 0.7152f * c.y + 0.0722f * c.z; }
inline float safeSqrt(float x) { return std::sqrt(std::max(0.f, x)); }
inline float sqr(float x) { return x * x; }

}  // namespace lucent
