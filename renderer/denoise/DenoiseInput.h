#pragma once
// What the denoisers see of a film (Film.h): per pixel the colour of all its samples and of its two
// halves, A (the samples before the live octave) and B (those in it), the noise of the halves, and the
// same halves of the feature layers. The halves are the film's own octave split, so at power-of-two
// sample counts they are two equal nets, and the farm's merged films split the same way.
//
// Noise. The squared difference of the halves D = (A - B)^2 is an unbiased but one-sample measure of
// E[D] = var(A) + var(B) - 2 cov(A, B); the sample variance s^2 (Film::keepSampleVariance) has many
// degrees of freedom but, taken as independent samples' (s^2 (1/nA + 1/nB)), overstates E[D] for
// stratified samplers. As Rousselle et al. 2012 do with their two buffers, each pixel's i.i.d. value is
// scaled by the local ratio of the two (over a 7x7 window), which keeps the sample variance's detail
// and the halves' calibration. E[D] is then split into var(A), var(B) and cov(A, B) by the film's own
// error model (Film::halfModel): Sobol halves of one power-of-two block are negatively correlated.
#include <algorithm>
#include <cstdint>
#include <vector>

#include "renderer/denoise/Plane.h"
#include "renderer/image/Film.h"

namespace lucent::denoise {

// Demodulation divides the colour by albedo + this: black surfaces keep their (tiny) colour instead of
// blowing up.
inline constexpr float kAlbedoFloor = 0.01f;

struct DenoiseInput {
  int width = 0, height = 0;
  // False when the film cannot be split (fewer than two samples, index-less raster samples): then a = b =
  // mean and the variances are a spatial estimate.
  bool halves = false;
  bool features = false;  // the film keeps feature layers
  // The colour demodulated: each half divided by its own albedo (+ kAlbedoFloor; by 1 without
  // features), so that the denoisers filter irradiance and texture stays exactly where the albedo has
  // it; out_A is multiplied back by modA, out_B by modB. mean = alpha a + beta b, dvar likewise scaled.
  Plane mean[3], a[3], b[3];
  Plane modA[3], modB[3];
  Plane na, nb;           // sample counts of the halves (na + nb = n)
  Plane dvar[3];          // E[(A - B)^2] per channel, estimated as above
  // The split of E[D] into the halves' variances and covariance (film-wide ratios, Film::halfModel).
  double kA = 0.5, kB = 0.5, kCov = 0.0;
  // Features: halves and the per-sample variance (a half's variance is fvar / na or fvar / nb).
  Plane fa[kFeatureChannels], fb[kFeatureChannels], fvar[kFeatureChannels];

  // Fills every plane from the film (reusing allocations), on `threads` workers.
  void fill(const Film& film, int threads);
  float varA(int c, std::size_t i) const { return float(kA) * dvar[c].v[i]; }
  float varB(int c, std::size_t i) const { return float(kB) * dvar[c].v[i]; }
  float cov(int c, std::size_t i) const { return float(kCov) * dvar[c].v[i]; }
  float alpha(std::size_t i) const {
    const float n = na.v[i] + nb.v[i];
    return n > 0.f ? na.v[i] / n : 0.5f;
  }
  // The error estimate of a denoised image out = alpha out_A + beta out_B (out_A made from A's samples,
  // out_B from B's) at pixel i, in one channel, relative as CONTRACT §4's measure (before the mean over pixels
  // and the root): the disagreement of the denoised halves. For halves whose errors are independent,
  // with variances in inverse proportion to their sample counts, E[(out_A - out_B)^2] alpha beta is
  // var(out). It is the denoised image's remaining noise; what the filter took away with the noise (its
  // bias) is not in it.
  //
  // Why not the usual cross-half MSE estimate, (out_A - B)^2 - var(B): it needs var(B) to a fraction
  // of the denoised MSE, a few percent of var(B), and the halves of a Sobol net are correlated by an
  // amount no film statistic gives that precisely (the classic Cornell box at 16 spp: var(B) taken 10 %
  // high gives an MSE of -5 times the true one). NFOR's candidate choice uses that estimate all the
  // same: there var(B) is the same for every candidate and cancels.
  double relativeMse(std::size_t i, float outA, float outB) const {
    const float al = alpha(i), be = 1.f - al;
    const double out = double(al) * outA + double(be) * outB;
    const double d = double(outA) - double(outB);
    return double(al * be) * d * d / (out * out + 0.01);
  }
  // var of the whole pixel's mean, alpha A + beta B.
  float varMean(int c, std::size_t i) const {
    const float al = alpha(i), be = 1.f - al;
    return al * al * varA(c, i) + be * be * varB(c, i) + 2.f * al * be * cov(c, i);
  }
  std::size_t bytes() const;

private:
  void estimateVariance(bool sampleVariance);
  void demodulate();
  Plane tmp_, tmp2_, tmp3_;
  std::vector<std::uint8_t> split_;
};

}  // namespace lucent::denoise
