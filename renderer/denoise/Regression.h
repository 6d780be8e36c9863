#pragma once
// NFOR's collaborative first-order regression (Bitterli et al. 2016, section 5.2): around every centre
// pixel c a weighted least-squares fit of the image over the (2R+1)^2 window against the features
// (and the screen position), y(q) ~ beta_c . (1, q - c, f(q) - f(c)), with NL-means weights from the
// guide; each fit then predicts every pixel of its window, and a pixel's result is the weighted mean of
// the predictions of all the windows it lies in. Fitting on features reproduces what they explain
// (texture, edges, normals) exactly while the noise averages out.
//
// Cost. The fits are made at every `stride`-th pixel in x and y only (the windows still cover every
// pixel many times: (2R+1)^2 / stride^2 predictions a pixel), and the strengths share one pass: the
// patch distance of a strength k is the k = 1 distance over k^2, so one distance per neighbour gives
// both strengths' weights and one set of regressors serves both fits.
#include <vector>

#include "renderer/denoise/NlMeans.h"

namespace lucent::denoise {

struct RegressionScratch {
  std::vector<float> dist;  // centres of a tile x (2R+1)^2 offsets
  std::vector<float> rows;  // one window's regressors, image, weights and predictions, by quantity
  NlmScratch nlm;
};

struct RegressionParams {
  int F = 3;       // patch radius of the weights
  int R = 9;       // window radius
  int stride = 2;  // fit at every stride-th pixel in x and y
  int strengths = 2;
  float k[2] = {0.5f, 1.f};  // NL-means strengths
};

// out[s][c] (s < p.strengths, 3 channels) = the regression of y_c on `features` (nf planes) with the
// guide's weights at strength p.k[s]. `ridge` is each feature's regularisation scale (its variance over
// the image); wsum[s] are scratch planes. out may not alias y.
void collaborativeRegression(const Plane* const* y, const Guide& guide, const Plane* const* features, int nf,
                             const float* ridge, const RegressionParams& p, int threads, Plane* const (*out)[3],
                             Plane* wsum, std::vector<RegressionScratch>& scratch);

}  // namespace lucent::denoise
