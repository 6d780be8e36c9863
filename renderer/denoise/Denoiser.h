#pragma once
// A job's denoisers over its film (renderer/image/Film.h): NFOR (Nfor.h) for final images, the a-trous
// filter (Atrous.h) for streamed previews. Both return, with the image, their own estimate of its
// relative error (CONTRACT §4's measure, as Film::errorEstimate gives it for the raw image). The
// buffers are made at the first use and reused: one Denoiser per job.
#include <cstddef>
#include <memory>

#include "renderer/core/Parallel.h"
#include "renderer/image/Film.h"

namespace lucent {

class Denoiser {
public:
  explicit Denoiser(int threads = 0);
  ~Denoiser();
  Denoiser(const Denoiser&) = delete;
  Denoiser& operator=(const Denoiser&) = delete;

  // NFOR of the film into out. A film that cannot be split into halves (one sample a pixel) gets the
  // preview filter instead. Returns the error estimate of out (infinity when it cannot be estimated),
  // over the pixels of `region` alone when given (a window of a bigger frame: its inner tile).
  double denoise(const Film& film, Image& out, const Tile* region = nullptr);
  // The preview filter of the film into out, and its error estimate.
  double preview(const Film& film, Image& out, const Tile* region = nullptr);
  // How far (in pixels) a pixel of NFOR's result depends on the input: a window of a frame grown by this
  // on every side denoises its inner part as the whole frame would (up to the order of float sums).
  static int reach();
  // Bytes the denoiser holds now (its planes grow to the largest film it has seen).
  std::size_t bytes() const;
  // What a w x h film's denoising allocates at most (NFOR's planes, the input's, per-worker scratch).
  static std::size_t estimateBytes(int width, int height, int threads);

private:
  struct Impl;
  std::unique_ptr<Impl> impl_;
};

}  // namespace lucent
