#pragma once
// Non-local means weights with Rousselle et al.'s (2012) variance-cancelling distance, the building
// block of NFOR (feature prefiltering, the regression's weights, filtering of the MSE and selection
// maps). The weight of neighbour q = p + o for pixel p compares the patches around them:
//   d_c(s, s + o) = ((g_c(s) - g_c(s+o))^2 - (v_c(s) + min(v_c(s), v_c(s+o)))) / (eps + k^2 (v_c(s) + v_c(s+o)))
//   w(p, q) = exp(-max(0, mean over the guide's channels and the (2F+1)^2 patch of d))
// so that two pixels that differ by no more than their noise weigh ~1 whatever the noise level. The
// weights of one offset are computed for a whole tile at once (the patch sums are a box filter).
#include <vector>

#include "renderer/denoise/Plane.h"

namespace lucent::denoise {

struct Guide {
  static constexpr int kMax = 8;
  int n = 0;
  const Plane* g[kMax] = {};
  const Plane* var[kMax] = {};  // the variance of g's pixels is var * varScale (* scale(p), if given)
  float varScale[kMax] = {};
  const Plane* scale = nullptr;  // per-pixel factor of every channel's variance (e.g. 1 / sample count)
  void add(const Plane& channel, const Plane& variance, float s = 1.f) {
    g[n] = &channel, var[n] = &variance, varScale[n] = s;
    ++n;
  }
  float variance(int c, std::size_t i) const { return var[c]->v[i] * varScale[c] * (scale ? scale->v[i] : 1.f); }
};

// Per-worker buffers of the weight computation (sized on first use, reused).
struct NlmScratch {
  std::vector<float> dist, tmp, box, weights, acc;
};

// The patch distances (the mean of d over the channels and the patch, for k = 1: d scales as 1 / k^2)
// of the pixels p of `rect` on the stride grid (x % stride == 0 and y % stride == 0, x and y in image
// coordinates) for the offset (dx, dy), grid-major into out (grid pixel g at out[g * outStride]);
// +infinity where p + (dx, dy) is outside the image. Returns the grid's width (its height is the number
// of grid rows in rect).
int nlmDistances(const Guide& guide, const Rect& rect, int dx, int dy, int F, int stride, float* out, NlmScratch& s,
                 std::size_t outStride = 1);
// The weights w(p, p + (dx, dy)) for the pixels p of `rect` into out (row-major over rect); 0 where
// p + (dx, dy) is outside the image.
void nlmWeights(const Guide& guide, const Rect& rect, int dx, int dy, int F, float k, float* out, NlmScratch& s);
// The first multiple of stride >= v (v >= 0), and the number of multiples of stride in [a, b).
inline int gridStart(int v, int stride) { return (v + stride - 1) / stride * stride; }
inline int gridCount(int a, int b, int stride) { return b > gridStart(a, stride) ? (b - gridStart(a, stride) + stride - 1) / stride : 0; }

// NL-means of n channels: out_c(p) = sum_q w(p, q) in_c(q) / sum_q w(p, q) over the (2R+1)^2 window.
// out may not alias in.
void nlmFilter(const Plane* const* in, Plane* const* out, int n, const Guide& guide, int F, int R, float k, int threads,
               std::vector<NlmScratch>& scratch);

}  // namespace lucent::denoise
