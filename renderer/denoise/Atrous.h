#pragma once
// The preview filter: the edge-avoiding a-trous wavelet filter (Dammertz, Sewtz, Hanika, Lensch 2010) as
// SVGF's spatial part uses it (Schied et al. 2017): passes of a 5x5 B3-spline kernel with holes (steps 1, 2, 4, 8, 16: a 61x61 footprint for 125 taps a pixel) over the albedo-demodulated image, each
// tap weighted by the normals' agreement, the depths' (relative to the local depth gradient) and the
// luminances' (relative to the local noise, whose variance is filtered along with the image). A few tens
// of times cheaper than NFOR, for streamed previews. The halves are filtered with the same weights, so
// the result is alpha out_A + beta out_B and its error is estimated as NFOR's is.
#include <vector>

#include "renderer/denoise/DenoiseInput.h"
#include "renderer/image/Film.h"

namespace lucent::denoise {

struct AtrousOptions {
  int threads = 0;
  // SVGF runs five passes (steps up to 16) on its temporally accumulated input; here, on the raw film,
  // two (steps 1 and 2, a 13 x 13 footprint) measured best: on the classic Cornell box, scenes/materials
  // and scenes/textured at 16 and 64 spp five passes were no more accurate (+-10 %), 2.5 times the cost,
  // and biased enough (blurred light) that the halves' disagreement saw 36-45 % of their error.
  int iterations = 2;
  float sigmaLuminance = 4.f;  // SVGF's sigma_l
  float sigmaNormal = 128.f;   // the exponent of max(0, n_p . n_q)
  float sigmaDepth = 1.f;
};

class Atrous {
public:
  explicit Atrous(AtrousOptions options = {}) : o_(options) {}
  // Filters `in` into out; returns the error estimate of out (over the pixels of `region` only, when
  // given; infinity without halves).
  double run(const DenoiseInput& in, Image& out, const Rect* region = nullptr);
  std::size_t bytes() const;

private:
  AtrousOptions o_;
  // The current and next level of the demodulated halves (A rgb, B rgb) and the luminance variance.
  Plane cur_[7], next_[7];
  Plane normal_[3], depth_, depthScale_, depthFloor_, noNormal_, lum_, sigmaInv_, tmp_, alpha_;
  std::vector<std::vector<float>> scratch_;  // per worker: a row's sums
};

}  // namespace lucent::denoise
