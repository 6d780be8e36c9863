#pragma once
// IEEE 754 binary16 ("half") conversions, in software: compact textures keep 16-bit and float sources
// as halves (shading/Texture.h). Decoding is on the lookup path: branch-free, exact for every finite
// half. Encoding (at load) rounds to nearest even and clamps to the finite range (+-65504), so a stored
// texel is never Inf.
#include <cstdint>
#include <cstring>

namespace lucent {

inline float halfToFloat(std::uint16_t h) {
  // The exponent and mantissa shifted into a float's place are the value times 2^-112 (subnormal halves
  // land on subnormal floats): one multiply by 2^112 rescales both exactly. Finite halves only.
  const std::uint32_t bits = std::uint32_t(h & 0x7fffu) << 13;
  float f;
  std::memcpy(&f, &bits, sizeof f);
  f *= 5.192296858534828e+33f;  // 2^112
  std::uint32_t out;
  std::memcpy(&out, &f, sizeof out);
  out |= std::uint32_t(h & 0x8000u) << 16;
  std::memcpy(&f, &out, sizeof f);
  return f;
}

inline std::uint16_t floatToHalf(float v) {
  std::uint32_t x;
  std::memcpy(&x, &v, sizeof x);
  const std::uint16_t sign = std::uint16_t((x >> 16) & 0x8000u);
  x &= 0x7fffffffu;
  if (x >= 0x477fefffu) return sign | 0x7bffu;  // >= 65520 - (rounds to Inf) and NaN: the largest finite
  if (x < 0x38800000u) {
    // Subnormal half (or zero): the value in units of 2^-24, rounded to nearest even.
    if (x < 0x33000000u) return sign;  // below half the smallest subnormal
    const std::uint32_t mant = (x & 0x7fffffu) | 0x800000u;
    const int shift = 126 - int(x >> 23);  // 14..24
    const std::uint32_t q = mant >> shift, rem = mant & ((1u << shift) - 1u), halfway = 1u << (shift - 1);
    return sign | std::uint16_t(q + (rem > halfway || (rem == halfway && (q & 1u))));
  }
  // Normal: rebias the exponent, round the 13 dropped mantissa bits to nearest even (a carry into the
  // exponent is the correct next binade).
  const std::uint32_t r = x - 0x38000000u;
  return sign | std::uint16_t((r + 0x0fffu + ((r >> 13) & 1u)) >> 13);
}

}  // namespace lucent
