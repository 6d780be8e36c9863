#pragma once
// Small, fast, well-tested generators. Construct one per (pixel, sample) stream, never per call.
#include <cstdint>

namespace lucent {

// 64-bit mix (splitmix64 finalizer): hashes integers into well-distributed 64-bit values.
inline std::uint64_t mix64(std::uint64_t x) {
  x ^= x >> 30;
  x *= 0xbf58476d1ce4e5b9ULL;
  x ^= x >> 27;
  x *= 0x94d049bb133111ebULL;
  x ^= x >> 31;
  return x;
}

inline std::uint64_t hashCombine(std::uint64_t a, std::uint64_t b) { return mix64(a ^ (mix64(b) + 0x9e3779b97f4a7c15ULL)); }

template <typename... T>
inline std::uint64_t hashValues(std::uint64_t first, T... rest) {
  std::uint64_t h = mix64(first);
  ((h = hashCombine(h, static_cast<std::uint64_t>(rest))), ...);
  return h;
}

// PCG32 (O'Neill 2014): 64-bit state, 32-bit output.
class Pcg32 {
public:
  Pcg32() = default;
  explicit Pcg32(std::uint64_t seed, std::uint64_t stream = 0xda3e39cb94b95bdbULL) { setSequence(seed, stream); }
  void setSequence(std::uint64_t seed, std::uint64_t stream) {
    state_ = 0;
    inc_ = (stream << 1u) | 1u;
    next();
    state_ += seed;
    next();
  }
  std::uint32_t next() {
    std::uint64_t old = state_;
    state_ = old * 6364136223846793005ULL + inc_;
    auto xorshifted = static_cast<std::uint32_t>(((old >> 18u) ^ old) >> 27u);
    auto rot = static_cast<std::uint32_t>(old >> 59u);
    return (xorshifted >> rot) | (xorshifted << ((~rot + 1u) & 31));
  }
  // Uniform in [0, 1), never 1.
  float uniform() { return static_cast<float>(next() >> 8) * 0x1p-24f; }
  double uniformDouble() { return static_cast<double>(((std::uint64_t)next() << 21) ^ next()) * 0x1p-53; }

private:
  std::uint64_t state_ = 0x853c49e6748fea9bULL;
  std::uint64_t inc_ = 0xda3e39cb94b95bdbULL;
};

}  // namespace lucent
