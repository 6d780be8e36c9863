#pragma once
// MSAA sample positions (the standard Direct3D 11 patterns: rotated grid for 4x, the 16x pattern) and the
// per-pass sub-pixel jitter that makes raster passes a progressive supersampler.
#include <cmath>
#include <cstdint>

#include "renderer/core/Math.h"
#include "renderer/core/Rng.h"

namespace lucent::raster {

inline constexpr int kMaxMsaa = 16;

// Offsets from the pixel centre in 1/16 pixel units (D3D11 standard sample positions).
struct SamplePattern {
  int count = 1;
  int dx[kMaxMsaa] = {};
  int dy[kMaxMsaa] = {};

  static SamplePattern make(int msaa) {
    SamplePattern p;
    static constexpr int k4[4][2] = {{-2, -6}, {6, -2}, {-6, 2}, {2, 6}};
    static constexpr int k16[16][2] = {{1, 1},  {-1, -3}, {-3, 2},  {4, -1}, {-5, -2}, {2, 5},  {5, 3}, {3, -5},
                                       {-2, 6}, {0, -7},  {-4, -6}, {-6, 4}, {-8, 0},  {7, -4}, {6, 7}, {-7, -8}};
    if (msaa >= 16) {
      p.count = 16;
      for (int i = 0; i < 16; ++i) p.dx[i] = k16[i][0], p.dy[i] = k16[i][1];
    } else if (msaa >= 4) {
      p.count = 4;
      for (int i = 0; i < 4; ++i) p.dx[i] = k4[i][0], p.dy[i] = k4[i][1];
    } else {
      p.count = 1;
    }
    return p;
  }
};

// Sub-pixel jitter of pass `index`, in pixels, in [-0.5, 0.5)^2 scaled by `cell` (1 for the raster
// passes: the MSAA pattern is shifted toroidally within the pixel by this amount). Index 0 is
// exactly the pixel centre (no shift). The R2 sequence (Roberts 2018, the plastic-number Kronecker
// lattice) is low-discrepancy in 2D for every prefix, so any number of passes covers the cell evenly.
// `seed` (render.seed) rotates the whole sequence (Cranley-Patterson), so different seeds give
// independent estimates while seed 0 keeps pass 0 at the pixel centre.
inline Vec2 passJitter(std::uint64_t index, float cell, std::uint64_t seed = 0) {
  constexpr double a1 = 0.75487766624669276005, a2 = 0.56984029099805326591;
  const double n = static_cast<double>(index);
  double ru = 0.0, rv = 0.0;
  if (seed != 0) {
    const std::uint64_t h = mix64(seed ^ 0x5ea5ea5ea5ea5ea5ULL);
    ru = double(h >> 40) * 0x1p-24;
    rv = double((h >> 16) & 0xffffff) * 0x1p-24;
  }
  double u = 0.5 + ru + a1 * n, v = 0.5 + rv + a2 * n;
  u -= std::floor(u);
  v -= std::floor(v);
  return Vec2(static_cast<float>((u - 0.5) * cell), static_cast<float>((v - 0.5) * cell));
}

}  // namespace lucent::raster
