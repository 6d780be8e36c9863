#include "renderer/denoise/Denoiser.h"

#include "renderer/denoise/Atrous.h"
#include "renderer/denoise/DenoiseInput.h"
#include "renderer/denoise/Nfor.h"

namespace lucent {

struct Denoiser::Impl {
  int threads;
  denoise::DenoiseInput input;
  denoise::Nfor nfor;
  denoise::Atrous atrous;
  explicit Impl(int t) : threads(t), nfor(nforOptions(t)), atrous(atrousOptions(t)) {}
  static denoise::NforOptions nforOptions(int t) {
    denoise::NforOptions o;
    o.threads = t;
    return o;
  }
  static denoise::AtrousOptions atrousOptions(int t) {
    denoise::AtrousOptions o;
    o.threads = t;
    return o;
  }
};

Denoiser::Denoiser(int threads) : impl_(std::make_unique<Impl>(threads)) {}
Denoiser::~Denoiser() = default;

double Denoiser::denoise(const Film& film, Image& out) {
  impl_->input.fill(film, impl_->threads);
  if (!impl_->input.halves) return impl_->atrous.run(impl_->input, out);
  return impl_->nfor.run(impl_->input, out);
}

double Denoiser::preview(const Film& film, Image& out) {
  impl_->input.fill(film, impl_->threads);
  return impl_->atrous.run(impl_->input, out);
}

std::size_t Denoiser::bytes() const { return impl_->input.bytes() + impl_->nfor.bytes() + impl_->atrous.bytes(); }

std::size_t Denoiser::estimateBytes(int width, int height, int threads) {
  const std::size_t px = std::size_t(width) * std::size_t(height);
  // Planes of 4 bytes a pixel: the input 35 (+ 5 of its scratch), NFOR 46, the preview filter 32; the
  // regression's per-worker weights (361 offsets of a 32 x 32 tile).
  const std::size_t planes = 40 + 46 + 32;
  return planes * 4 * px + std::size_t(denoise::workers(threads)) * 361 * 1024 * 4;
}

}  // namespace lucent
