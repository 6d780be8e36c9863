#include "renderer/core/Sampler.h"

#if defined(__SSE2__)
#include <emmintrin.h>
#endif
#if defined(__x86_64__) || defined(__i386__)
#include <immintrin.h>
#endif

namespace lucent {

namespace {

// reverseBits(dim1(i)) without tables: dim1's columns, bit-reversed, are the rows of Pascal's triangle
// mod 2 (column k = (1 + x)^k over GF(2)), so by Lucas' theorem output bit j is the XOR of the bits k of i
// whose set bits contain j's. Five butterfly steps of that superset transform, the same in SSE2 lanes.
[[maybe_unused]] inline std::uint32_t dim1ReversedBits(std::uint32_t i) {
  i ^= (i >> 1) & 0x55555555u;
  i ^= (i >> 2) & 0x33333333u;
  i ^= (i >> 4) & 0x0f0f0f0fu;
  i ^= (i >> 8) & 0x00ff00ffu;
  i ^= (i >> 16) & 0x0000ffffu;
  return i;
}

#if defined(__SSE2__)
// 32-bit products modulo 2^32 of four lanes (SSE2 has no pmulld): the even and odd lanes through the
// 64-bit unsigned multiply, put back in place.
inline __m128i mullo32(__m128i a, __m128i b) {
  const __m128i even = _mm_mul_epu32(a, b);
  const __m128i odd = _mm_mul_epu32(_mm_srli_epi64(a, 32), _mm_srli_epi64(b, 32));
  return _mm_unpacklo_epi32(_mm_shuffle_epi32(even, _MM_SHUFFLE(0, 0, 2, 0)), _mm_shuffle_epi32(odd, _MM_SHUFFLE(0, 0, 2, 0)));
}

// sobol::lkPermutation in four lanes.
inline __m128i lkPermutation4(__m128i x, __m128i seed) {
  x = _mm_xor_si128(x, mullo32(x, _mm_set1_epi32(0x3d20adea)));
  x = _mm_add_epi32(x, seed);
  x = mullo32(x, _mm_or_si128(_mm_srli_epi32(seed, 16), _mm_set1_epi32(1)));
  x = _mm_xor_si128(x, mullo32(x, _mm_set1_epi32(0x05526c56)));
  x = _mm_xor_si128(x, mullo32(x, _mm_set1_epi32(0x53a22864)));
  return x;
}

inline __m128i swapBits(__m128i x, int shift, int mask) {
  const __m128i m = _mm_set1_epi32(mask);
  return _mm_or_si128(_mm_and_si128(_mm_srli_epi32(x, shift), m), _mm_slli_epi32(_mm_and_si128(x, m), shift));
}

// sobol::reverseBits in four lanes.
inline __m128i reverseBits4(__m128i x) {
  x = swapBits(x, 1, 0x55555555);
  x = swapBits(x, 2, 0x33333333);
  x = swapBits(x, 4, 0x0f0f0f0f);
  x = swapBits(x, 8, 0x00ff00ff);
  return _mm_or_si128(_mm_srli_epi32(x, 16), _mm_slli_epi32(x, 16));
}

inline __m128i dim1ReversedBits4(__m128i i) {
  i = _mm_xor_si128(i, _mm_and_si128(_mm_srli_epi32(i, 1), _mm_set1_epi32(0x55555555)));
  i = _mm_xor_si128(i, _mm_and_si128(_mm_srli_epi32(i, 2), _mm_set1_epi32(0x33333333)));
  i = _mm_xor_si128(i, _mm_and_si128(_mm_srli_epi32(i, 4), _mm_set1_epi32(0x0f0f0f0f)));
  i = _mm_xor_si128(i, _mm_and_si128(_mm_srli_epi32(i, 8), _mm_set1_epi32(0x00ff00ff)));
  return _mm_xor_si128(i, _mm_srli_epi32(i, 16));
}

// sobol::toFloat in four lanes: x >> 8 is below 2^24, so the signed conversion is exact, as the
// unsigned one of the scalar version.
inline __m128 toFloat4(__m128i x) { return _mm_mul_ps(_mm_cvtepi32_ps(_mm_srli_epi32(x, 8)), _mm_set1_ps(0x1p-24f)); }
#endif

#if defined(__x86_64__) || defined(__i386__)
#define LUCENT_SAMPLER_AVX2 1
// The same eight lanes at a time with AVX2 (chosen at run time: the baseline build targets SSE2).
// Integer arithmetic and an exact conversion, so both give the same numbers bit for bit.
__attribute__((target("avx2"))) inline __m256i lkPermutation8(__m256i x, __m256i seed) {
  x = _mm256_xor_si256(x, _mm256_mullo_epi32(x, _mm256_set1_epi32(0x3d20adea)));
  x = _mm256_add_epi32(x, seed);
  x = _mm256_mullo_epi32(x, _mm256_or_si256(_mm256_srli_epi32(seed, 16), _mm256_set1_epi32(1)));
  x = _mm256_xor_si256(x, _mm256_mullo_epi32(x, _mm256_set1_epi32(0x05526c56)));
  x = _mm256_xor_si256(x, _mm256_mullo_epi32(x, _mm256_set1_epi32(0x53a22864)));
  return x;
}

// Bytes reversed in each 32-bit lane, then the bits of each byte through a nibble table.
__attribute__((target("avx2"))) inline __m256i reverseBits8(__m256i x) {
  const __m256i bytes = _mm256_setr_epi8(3, 2, 1, 0, 7, 6, 5, 4, 11, 10, 9, 8, 15, 14, 13, 12, 3, 2, 1, 0, 7, 6, 5, 4,
                                         11, 10, 9, 8, 15, 14, 13, 12);
  const __m256i nibbles = _mm256_setr_epi8(0, 8, 4, 12, 2, 10, 6, 14, 1, 9, 5, 13, 3, 11, 7, 15, 0, 8, 4, 12, 2, 10, 6,
                                           14, 1, 9, 5, 13, 3, 11, 7, 15);
  const __m256i low = _mm256_set1_epi8(0x0f);
  x = _mm256_shuffle_epi8(x, bytes);
  const __m256i lo = _mm256_shuffle_epi8(nibbles, _mm256_and_si256(x, low));
  const __m256i hi = _mm256_shuffle_epi8(nibbles, _mm256_and_si256(_mm256_srli_epi16(x, 4), low));
  return _mm256_or_si256(_mm256_slli_epi16(lo, 4), hi);
}

__attribute__((target("avx2"))) inline __m256i dim1ReversedBits8(__m256i i) {
  i = _mm256_xor_si256(i, _mm256_and_si256(_mm256_srli_epi32(i, 1), _mm256_set1_epi32(0x55555555)));
  i = _mm256_xor_si256(i, _mm256_and_si256(_mm256_srli_epi32(i, 2), _mm256_set1_epi32(0x33333333)));
  i = _mm256_xor_si256(i, _mm256_and_si256(_mm256_srli_epi32(i, 4), _mm256_set1_epi32(0x0f0f0f0f)));
  i = _mm256_xor_si256(i, _mm256_and_si256(_mm256_srli_epi32(i, 8), _mm256_set1_epi32(0x00ff00ff)));
  return _mm256_xor_si256(i, _mm256_srli_epi32(i, 16));
}

// Pairs [0, m) of the seed arrays into xy (x0 y0 x1 y1 ...), m rounded up to 8.
__attribute__((target("avx2"))) void sobolPairsAvx2(const std::uint32_t* index, const std::uint32_t* shuffle,
                                                     const std::uint32_t* seed0, const std::uint32_t* seed1, int m,
                                                     float* xy) {
  const __m256 scale = _mm256_set1_ps(0x1p-24f);
  for (int k = 0; k < m; k += 8) {
    // (A lambda would not inherit the target attribute.)
    const __m256i vIndex = _mm256_load_si256(reinterpret_cast<const __m256i*>(index + k));
    const __m256i vShuffle = _mm256_load_si256(reinterpret_cast<const __m256i*>(shuffle + k));
    const __m256i vSeed0 = _mm256_load_si256(reinterpret_cast<const __m256i*>(seed0 + k));
    const __m256i vSeed1 = _mm256_load_si256(reinterpret_cast<const __m256i*>(seed1 + k));
    const __m256i i = reverseBits8(lkPermutation8(vIndex, vShuffle));
    const __m256i y0 = reverseBits8(lkPermutation8(i, vSeed0));
    const __m256i y1 = reverseBits8(lkPermutation8(dim1ReversedBits8(i), vSeed1));
    const __m256 x = _mm256_mul_ps(_mm256_cvtepi32_ps(_mm256_srli_epi32(y0, 8)), scale);
    const __m256 y = _mm256_mul_ps(_mm256_cvtepi32_ps(_mm256_srli_epi32(y1, 8)), scale);
    // (x0 y0 x1 y1 | x4 y4 x5 y5) and (x2 y2 x3 y3 | x6 y6 x7 y7), then the halves in order.
    const __m256 lo = _mm256_unpacklo_ps(x, y), hi = _mm256_unpackhi_ps(x, y);
    _mm256_store_ps(xy + 2 * k, _mm256_permute2f128_ps(lo, hi, 0x20));
    _mm256_store_ps(xy + 2 * k + 8, _mm256_permute2f128_ps(lo, hi, 0x31));
  }
}

#endif

}  // namespace

bool Sampler::hasAvx2() {
#if defined(LUCENT_SAMPLER_AVX2)
  static const bool yes = __builtin_cpu_supports("avx2");
  return yes;
#else
  return false;
#endif
}

void Sampler::sobolPairs(const Sampler* samplers, const int* lane, int n, int a, int b, Vec2* atA, Vec2* atB,
                         Simd simd) {
  // Per pair: the reversed sample index, the shuffle seed (low half of the dimension hash) and the two
  // scramble seeds (its high half, and scrambledPair's h2). Pair k at dimension offset a is slot k, at
  // b slot 16 + k, so one vector loop runs over both.
  constexpr int kLanes = 16;
  alignas(32) std::uint32_t index[2 * kLanes], shuffle[2 * kLanes], seed0[2 * kLanes], seed1[2 * kLanes];
  alignas(32) float xy[4 * kLanes];
  // Vector loops run over m slots of each half, m = n rounded up to the vector width.
  const int m = n <= 8 ? 8 : 16;
  std::uint64_t lastPixel = ~std::uint64_t(0);
  int lastDim = -1;
  std::uint32_t seeds[2][3] = {};
  for (int k = 0; k < n; ++k) {
    const Sampler& s = samplers[lane[k]];
    // Samplers of one pixel at one dimension (a pixel's samples side by side) share the seeds.
    if (s.dim_ != lastDim || s.pixelHash_ != lastPixel) {
      for (int pass = 0; pass < 2; ++pass) {
        const std::uint64_t h = s.dimensionHash(s.dim_ + (pass == 0 ? a : b));
        seeds[pass][0] = static_cast<std::uint32_t>(h);
        seeds[pass][1] = static_cast<std::uint32_t>(h >> 32);
        seeds[pass][2] = static_cast<std::uint32_t>((h * 0x9e3779b97f4a7c15ULL) >> 32) ^ static_cast<std::uint32_t>(h);
      }
      lastDim = s.dim_;
      lastPixel = s.pixelHash_;
    }
    for (int pass = 0; pass < 2; ++pass) {
      const int slot = pass * kLanes + k;
      index[slot] = s.indexReversed_;
      shuffle[slot] = seeds[pass][0];
      seed0[slot] = seeds[pass][1];
      seed1[slot] = seeds[pass][2];
    }
  }
  // Slots past n repeat slot 0 (computed, never read back).
  for (int k = n; k < m; ++k)
    for (const int base : {0, kLanes}) {
      index[base + k] = index[base];
      shuffle[base + k] = shuffle[base];
      seed0[base + k] = seed0[base];
      seed1[base + k] = seed1[base];
    }
#if defined(LUCENT_SAMPLER_AVX2)
  if (simd == Simd::Avx2 || (simd == Simd::Auto && hasAvx2())) {
    sobolPairsAvx2(index, shuffle, seed0, seed1, m, xy);
    sobolPairsAvx2(index + kLanes, shuffle + kLanes, seed0 + kLanes, seed1 + kLanes, m, xy + 2 * kLanes);
  } else
#endif
  {
#if defined(__SSE2__)
    for (int half = 0; half < 2; ++half)
      for (int k = half * kLanes; k < half * kLanes + m; k += 4) {
        const auto load = [&](const std::uint32_t* v) { return _mm_load_si128(reinterpret_cast<const __m128i*>(v + k)); };
        // get2D: i = owenScramble(index); then scrambledPair(i, h).
        const __m128i i = reverseBits4(lkPermutation4(load(index), load(shuffle)));
        const __m128 x = toFloat4(reverseBits4(lkPermutation4(i, load(seed0))));
        const __m128 y = toFloat4(reverseBits4(lkPermutation4(dim1ReversedBits4(i), load(seed1))));
        _mm_store_ps(xy + 2 * k, _mm_unpacklo_ps(x, y));
        _mm_store_ps(xy + 2 * k + 4, _mm_unpackhi_ps(x, y));
      }
#else
    for (int k = 0; k < 2 * kLanes; ++k) {
      const std::uint32_t i = sobol::reverseBits(sobol::lkPermutation(index[k], shuffle[k]));
      xy[2 * k] = sobol::toFloat(sobol::reverseBits(sobol::lkPermutation(i, seed0[k])));
      xy[2 * k + 1] = sobol::toFloat(sobol::reverseBits(sobol::lkPermutation(dim1ReversedBits(i), seed1[k])));
    }
#endif
  }
  for (int k = 0; k < n; ++k) {
    atA[k] = Vec2(xy[2 * k], xy[2 * k + 1]);
    atB[k] = Vec2(xy[2 * (kLanes + k)], xy[2 * (kLanes + k) + 1]);
  }
}

}  // namespace lucent
