#pragma once
// Per-sample random numbers for the kernels. A Sampler is a small value: start it at (pixel, sample
// index), then draw dimensions in a fixed order with get1D/get2D. The sample index is the global sample
// number within the pixel, so any range [first, first + count) of samples is reproducible on its own
// (jobs split across passes, threads or workers give the same numbers).
//
// Sobol: the first two Sobol dimensions, Owen-scrambled with Burley's hash-based nested uniform
// scrambling ("Practical Hash-based Owen Scrambling", JCGT 2020). Higher dimensions are padded: every
// 2D pair after the first gets its own Owen-shuffled sample index, and every dimension its own scramble, all seeded by
// hashing (pixel, dimension, seed). Power-of-two prefixes of the samples of a pixel stay (0,m,2)-nets in
// each pair, which is what gives lower error than independent numbers at equal sample counts.
// Independent: PCG32 seeded by hashing (pixel, sample index, seed), for comparison (render.sampler).
#include <cstdint>

#include "renderer/core/Math.h"
#include "renderer/core/Rng.h"
#include "renderer/scene/SceneDesc.h"

namespace lucent {

namespace sobol {

inline std::uint32_t reverseBits(std::uint32_t x) {
  x = ((x >> 1) & 0x55555555u) | ((x & 0x55555555u) << 1);
  x = ((x >> 2) & 0x33333333u) | ((x & 0x33333333u) << 2);
  x = ((x >> 4) & 0x0f0f0f0fu) | ((x & 0x0f0f0f0fu) << 4);
  return __builtin_bswap32(x);  // the byte and half-word swaps in one instruction
}

// Both halves of a 64-bit word reversed at once: reverseBits(hi) in the low half, reverseBits(lo) in
// the high half, for the cost of one 32-bit reversal (get2D's two output scrambles).
inline std::uint64_t reverseBits64(std::uint64_t x) {
  x = ((x >> 1) & 0x5555555555555555ull) | ((x & 0x5555555555555555ull) << 1);
  x = ((x >> 2) & 0x3333333333333333ull) | ((x & 0x3333333333333333ull) << 2);
  x = ((x >> 4) & 0x0f0f0f0f0f0f0f0full) | ((x & 0x0f0f0f0f0f0f0f0full) << 4);
  return __builtin_bswap64(x);
}

// Laine-Karras style hash whose output bit k depends only on input bits <= k: applied to the
// bit-reversed value it is a nested uniform (Owen) scramble in base 2.
inline std::uint32_t lkPermutation(std::uint32_t x, std::uint32_t seed) {
  x ^= x * 0x3d20adeau;
  x += seed;
  x *= (seed >> 16) | 1u;
  x ^= x * 0x05526c56u;
  x ^= x * 0x53a22864u;
  return x;
}

inline std::uint32_t owenScramble(std::uint32_t x, std::uint32_t seed) {
  return reverseBits(lkPermutation(reverseBits(x), seed));
}

// Sobol dimension 0 (van der Corput) and dimension 1 (generator matrix = Pascal triangle mod 2), as
// 32-bit fixed-point fractions.
inline std::uint32_t dim0(std::uint32_t i) { return reverseBits(i); }
// Column k of the dimension-1 generator matrix (for bit k of the index).
constexpr std::uint32_t dim1Column(int k) {
  std::uint32_t v = 1u << 31;
  for (int j = 0; j < k; ++j) v ^= v >> 1;
  return v;
}
// The matrix-vector product over GF(2) a byte at a time: the scrambled index has all 32 bits set at
// random, so a bit loop would take 32 steps per sample.
struct Dim1Tables {
  std::uint32_t t[4][256];
  std::uint32_t rt[4][256];
  constexpr Dim1Tables() : t{}, rt{} {
    for (int b = 0; b < 4; ++b)
      for (int x = 0; x < 256; ++x) {
        std::uint32_t r = 0;
        for (int k = 0; k < 8; ++k)
          if (x & (1 << k)) r ^= dim1Column(8 * b + k);
        t[b][x] = r;
        // Bit-reversed as well: owenScramble reverses its input first, so storing the reversed
        // column sums saves a reversal per sample.
        std::uint32_t rev = 0;
        for (int k = 0; k < 32; ++k)
          if (r & (1u << k)) rev |= 1u << (31 - k);
        rt[b][x] = rev;
      }
  }
};
inline constexpr Dim1Tables kDim1Tables{};
inline std::uint32_t dim1(std::uint32_t i) {
  const auto& t = kDim1Tables.t;
  return t[0][i & 255u] ^ t[1][(i >> 8) & 255u] ^ t[2][(i >> 16) & 255u] ^ t[3][i >> 24];
}
// reverseBits(dim1(i)).
inline std::uint32_t dim1Reversed(std::uint32_t i) {
  const auto& t = kDim1Tables.rt;
  return t[0][i & 255u] ^ t[1][(i >> 8) & 255u] ^ t[2][(i >> 16) & 255u] ^ t[3][i >> 24];
}

// [0, 1) float from a 32-bit fixed-point fraction; the top 24 bits so the result never rounds to 1.
inline float toFloat(std::uint32_t x) { return static_cast<float>(x >> 8) * 0x1p-24f; }

}  // namespace sobol

class Sampler {
public:
  Sampler() = default;
  Sampler(SamplerType type, std::uint64_t seed) : type_(type), seed_(seed) {}

  // Begins sample `index` of pixel (x, y); resets the dimension counter.
  void start(int x, int y, std::uint64_t index) {
    startPixel(x, y);
    startSample(index);
  }
  // The same in two steps, so the per-pixel hash is computed once for all samples of a pixel.
  void startPixel(int x, int y) {
    pixelHash_ = hashValues(seed_, static_cast<std::uint64_t>(static_cast<std::uint32_t>(x)),
                            static_cast<std::uint64_t>(static_cast<std::uint32_t>(y)));
  }
  void startSample(std::uint64_t index) {
    index_ = index;
    indexReversed_ = sobol::reverseBits(static_cast<std::uint32_t>(index));
    dim_ = 0;
    if (type_ == SamplerType::Independent) rng_.setSequence(hashCombine(pixelHash_, index), pixelHash_);
  }

  [[gnu::always_inline]] float get1D() {
    if (type_ == SamplerType::Independent) return rng_.uniform();
    const std::uint64_t h = dimensionHash(dim_++);
    // owenScramble(dim0(i)) with i = owenScramble(index): dim0 is a reversal, which cancels the
    // scramble's own input reversal.
    const std::uint32_t i = sobol::reverseBits(sobol::lkPermutation(indexReversed_, static_cast<std::uint32_t>(h)));
    return sobol::toFloat(sobol::reverseBits(sobol::lkPermutation(i, static_cast<std::uint32_t>(h >> 32))));
  }

  [[gnu::always_inline]] Vec2 get2D() {
    if (type_ == SamplerType::Independent) {
      const float a = rng_.uniform();
      return {a, rng_.uniform()};
    }
    const std::uint64_t h = dimensionHash(dim_);
    dim_ += 2;
    return scrambledPair(sobol::reverseBits(sobol::lkPermutation(indexReversed_, static_cast<std::uint32_t>(h))), h);
  }

  // The sample's first pair (dimensions 0 and 1, the pixel position; call it first): get2D without the
  // index shuffle. Every later pair is shuffled on its own, independently of this one, which is all the
  // padding needs (a pair's power-of-two prefixes are (0,m,2)-nets either way); it saves a scramble
  // round and a reversal per sample.
  [[gnu::always_inline]] Vec2 getFirst2D() {
    if (type_ == SamplerType::Independent || dim_ != 0) return get2D();
    dim_ = 2;
    return scrambledPair(static_cast<std::uint32_t>(index_), dimensionHash(0));
  }

  // A number whose stratification across a pixel's samples does not matter (the roulette's survival
  // test, deep in the path): a hash of (pixel, dimension, sample index), about a third of get1D's
  // instructions. It takes its dimension like get1D, so later dimensions keep their place.
  [[gnu::always_inline]] float getUnstratified1D() {
    if (type_ == SamplerType::Independent) return rng_.uniform();
    const std::uint64_t h = dimensionHash(dim_++);
    return sobol::toFloat(static_cast<std::uint32_t>(mix64(h + index_) >> 32));
  }

  // Moves past n dimensions without computing them: for a number the kernel would draw and not use
  // (the light choice when there is one light, the lobe choice of a one-lobe BSDF), so that the later
  // dimensions keep their place. The independent sampler's stream just continues.
  void skip(int n) { dim_ += n; }

  int dimension() const { return dim_; }
  SamplerType type() const { return type_; }

  // Sobol only: the pairs get2D would return at dimensions dimension() + a and dimension() + b of the
  // samplers samplers[lane[0..n)], bit for bit, computed for all of them at once (SSE2, four samplers at a
  // time; the pair's dimension hash once for a run of samplers of one pixel). A packet of paths draws its
  // step's two pairs (light point, BSDF direction) this way before the step and moves past them with
  // skip(2) where the step would call get2D. Leaves the samplers unchanged.
  // simd: the vector code to use (Auto: AVX2 where the CPU has it, else SSE2); for tests.
  enum class Simd { Auto, Sse2, Avx2 };
  static void sobolPairs(const Sampler* samplers, const int* lane, int n, int a, int b, Vec2* atA, Vec2* atB,
                         Simd simd = Simd::Auto);
  static bool hasAvx2();

private:
  // Sobol dimensions 0 and 1 of (shuffled) index i, Owen-scrambled with the seeds of dimension hash h.
  static Vec2 scrambledPair(std::uint32_t i, std::uint64_t h) {
    // A third independent 32-bit seed for the second dimension (a multiplicative hash of h is enough:
    // h is already well mixed).
    const auto h2 = static_cast<std::uint32_t>((h * 0x9e3779b97f4a7c15ULL) >> 32) ^ static_cast<std::uint32_t>(h);
    // owenScramble(dim0(i)): dim0 is a reversal, which cancels the scramble's own input reversal.
    const std::uint32_t y0 = sobol::lkPermutation(i, static_cast<std::uint32_t>(h >> 32));
    const std::uint32_t y1 = sobol::lkPermutation(sobol::dim1Reversed(i), h2);
    // The two output reversals in one: reverseBits(y0) lands in the high half, reverseBits(y1) in the low.
    const std::uint64_t r = sobol::reverseBits64(std::uint64_t(y0) | (std::uint64_t(y1) << 32));
    return {sobol::toFloat(static_cast<std::uint32_t>(r >> 32)), sobol::toFloat(static_cast<std::uint32_t>(r))};
  }
  std::uint64_t dimensionHash(int dim) const {
    return mix64(pixelHash_ + 0x9e3779b97f4a7c15ULL * static_cast<std::uint64_t>(dim + 1));
  }

  SamplerType type_ = SamplerType::Sobol;
  std::uint64_t seed_ = 0;
  std::uint64_t pixelHash_ = 0;
  std::uint64_t index_ = 0;
  std::uint32_t indexReversed_ = 0;
  int dim_ = 0;
  Pcg32 rng_;
};

}  // namespace lucent
