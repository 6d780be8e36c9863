#pragma once
// The layers a denoising job's EXR images carry beside the colour, so that users can run a denoiser
// of their own (OIDN and the like want albedo and normal; NFOR-style ones also the variance):
//   albedo.{R,G,B}, normal.{X,Y,Z}, depth.Z   the pixel means of the features (FeatureSample, Film.h)
//   variance.{R,G,B}                          each pixel's sample variance of its mean, s^2 / n (as if
//                                             the samples were independent: an upper bound for the
//                                             stratified Sobol sampler)
//   noisy.{R,G,B}                             with `noisy`: the raw colour (in the denoised image's file)
// Filled row by row from the film (nothing is held beside it). Empty for a film without features.
#include "renderer/image/Film.h"
#include "renderer/image/ImageIO.h"

namespace lucent {

ExtraChannels featureChannels(const Film& film, bool noisy);

}  // namespace lucent
