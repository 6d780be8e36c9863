#include "renderer/denoise/FeatureLayers.h"

#include <algorithm>

namespace lucent {

ExtraChannels featureChannels(const Film& film, bool noisy) {
  ExtraChannels x;
  if (!film.keepsFeatures()) return x;
  x.names = {"albedo.R", "albedo.G", "albedo.B", "normal.X", "normal.Y", "normal.Z", "depth.Z",
             "variance.R", "variance.G", "variance.B"};
  if (noisy) x.names.insert(x.names.end(), {"noisy.R", "noisy.G", "noisy.B"});
  const std::size_t nc = x.names.size();
  x.rows = [&film, nc, noisy](int y0, int y1, float* data) {
    for (int y = y0; y < y1; ++y)
      for (int x = 0; x < film.width(); ++x) {
        float* o = data + (std::size_t(y - y0) * std::size_t(film.width()) + std::size_t(x)) * nc;
        const Film::Pixel p = film.pixel(x, y);
        const Film::FeaturePixel f = film.featurePixel(x, y);
        const double n = double(p.n), inv = p.n ? 1.0 / n : 0.0;
        for (int k = 0; k < kFeatureChannels; ++k) o[k] = float(double(f.sum[k]) * inv);
        for (int c = 0; c < 3; ++c) {
          const double m = p.sum[c] * inv;
          o[7 + c] = p.n >= 2 && film.keepsVariance() ? float(std::max(0.0, (p.sumSq[c] - p.sum[c] * m) / (n - 1.0)) / n) : 0.f;
          if (noisy) o[10 + c] = float(m);
        }
      }
  };
  return x;
}

}  // namespace lucent
