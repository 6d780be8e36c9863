#include "renderer/denoise/Denoiser.h"

#include <optional>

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

namespace {
std::optional<denoise::Rect> rectOf(const Tile* t) {
  if (!t) return std::nullopt;
  return denoise::Rect{t->x0, t->y0, t->x1, t->y1};
}
}  // namespace

double Denoiser::denoise(const Film& film, Image& out, const Tile* region) {
  impl_->input.fill(film, impl_->threads);
  const std::optional<denoise::Rect> r = rectOf(region);
  if (!impl_->input.halves) return impl_->atrous.run(impl_->input, out, r ? &*r : nullptr);
  return impl_->nfor.run(impl_->input, out, r ? &*r : nullptr);
}

double Denoiser::preview(const Film& film, Image& out, const Tile* region) {
  impl_->input.fill(film, impl_->threads);
  const std::optional<denoise::Rect> r = rectOf(region);
  return impl_->atrous.run(impl_->input, out, r ? &*r : nullptr);
}

int Denoiser::reach() {
  // The noise estimate's 7 x 7 calibration window, the prefilter (radius + patch), the regression (its
  // window twice: a pixel's fits are centred up to R away and read R further, plus the weights' patch),
  // the MSE maps' and then the selection maps' filters (radius + patch each).
  const denoise::NforOptions o;
  return 3 + (o.prefilterRadius + o.prefilterPatch) + (2 * o.regression.R + o.regression.F) +
         2 * (o.mseRadius + o.msePatch);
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
