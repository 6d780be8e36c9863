#pragma once
// NFOR (Bitterli, Rousselle, Moon, Iglesias-Guitian, Adler, Mitchell, Jarosz, Novak 2016: "Nonlinearly
// Weighted First-Order Regression for Denoising Monte Carlo Renderings"), the structure of Tungsten's
// src/denoiser/, on a film's two halves A and B:
//   1. the features are prefiltered, each half with NL-means weights from the other (cross-filtering);
//   2. for each of two strengths k, A is regressed on B's features with weights from B, and B on A's
//      with weights from A (collaborative first-order regression, Regression.h): two independent
//      estimates of the denoised image per strength;
//   3. each candidate's MSE is estimated per pixel from the other half, (f_A - B)^2 - var(B) and the
//      same the other way, less the disagreement of the two; the unfiltered pixel is a third candidate
//      with MSE var(mean), so the choice can always fall back on the input;
//   4. the MSE maps are smoothed (NL-means on the image), each pixel takes the candidate of least MSE,
//      and that selection map is smoothed the same way into blend weights.
// All of it on the albedo-demodulated colour (DenoiseInput), multiplied back at the end. The result is
// alpha out_A + beta out_B (alpha, beta the halves' shares of the samples); the disagreement of out_A
// and out_B gives its error estimate (CONTRACT §4's measure, DenoiseInput::relativeMse) beside the
// film's estimate of the raw image.
#include <vector>

#include "renderer/denoise/DenoiseInput.h"
#include "renderer/denoise/Regression.h"
#include "renderer/image/Film.h"

namespace lucent::denoise {

// Tungsten's parameters, with smaller windows where the classic Cornell box, scenes/materials and
// scenes/textured at 16 and 64 spp showed no difference (within 2 %) and the time did (tests/bench/
// denoise): a regression window of 17 x 17 (Tungsten 19 x 19) fitted at every other pixel, feature
// prefiltering over 7 x 7 (11 x 11), MSE and selection maps over 15 x 15 (19 x 19).
struct NforOptions {
  int threads = 0;
  RegressionParams regression{3, 8, 2, 2, {0.5f, 1.f}};
  float strengths[2] = {0.5f, 1.f};
  int prefilterRadius = 3, prefilterPatch = 3;
  float prefilterK = 0.5f;
  int mseRadius = 7, msePatch = 1;
  float mseK = 1.f;
};

class Nfor {
public:
  explicit Nfor(NforOptions options = {}) : o_(options) {}
  // Denoises `in` (halves required: in.halves) into out; returns the error estimate of out (over the
  // pixels of `region` only, when given).
  double run(const DenoiseInput& in, Image& out, const Rect* region = nullptr);
  std::size_t bytes() const;
  const NforOptions& options() const { return o_; }

  // The candidates' blend weights of the last run (0: strength 0, 1: strength 1, 2: the raw pixel),
  // for tests and benchmarks.
  const Plane& selection(int i) const { return sel_[i]; }

private:
  NforOptions o_;
  Plane faP_[kFeatureChannels], fbP_[kFeatureChannels];
  Plane invNa_, invNb_;
  Plane fA_[2][3], fB_[2][3];
  Plane wsum_[2];
  Plane mse_[3], mseF_[3], sel_[3], varM_[3], tmp_[3];
  std::vector<NlmScratch> nlm_;
  std::vector<RegressionScratch> reg_;
};

}  // namespace lucent::denoise
