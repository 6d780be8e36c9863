#include "renderer/render/AdaptiveSampling.h"

#include <algorithm>
#include <cmath>
#include <limits>

#include "renderer/core/Error.h"

namespace lucent {

int AdaptiveSampling::automaticMinSpp(double threshold) {
  return std::max(4, int(std::ceil(16.0 / std::pow(threshold, 0.3))));
}

AdaptiveSampling::AdaptiveSampling(const AdaptiveSettings& s)
    : threshold_(s.threshold), minSpp_(s.min_spp > 0 ? s.min_spp : automaticMinSpp(s.threshold)) {
  if (!(threshold_ > 0)) throw Error("adaptive sampling: threshold must be > 0");
  const std::uint64_t m = std::uint64_t(std::max(minSpp_, kStep));
  firstCheck_ = (m + kStep - 1) / kStep * kStep;
}

double AdaptiveSampling::pixelError(const Film& film, int x, int y) const {
  const Film::OctaveState o = film.octaveState(x, y);
  const Film::Pixel p = film.pixel(x, y);
  // Both halves: the prefix [0, 2^live) (n1 samples, mean a) and the live octave (n2, mean b).
  if (o.live < 0 || o.prefixCount == 0 || p.n <= o.prefixCount) return std::numeric_limits<double>::infinity();
  const double n = double(p.n), n1 = double(o.prefixCount), n2 = n - n1;
  // |I - a| sqrt(n1 / n2) = |a - b| sqrt(n1 n2) / n, since I - a = (b - a) n2 / n.
  const double scale = std::sqrt(n1 * n2) / n;
  double diff = 0, L = 0;
  for (int c = 0; c < 3; ++c) {
    const double a = double(o.prefixMean[c]);
    const double b = (p.sum[c] - n1 * a) / n2;
    diff += std::fabs(a - b);
    L += p.sum[c] / n;
  }
  diff *= scale;
  L = std::max(L, 0.0);
  // Cycles' normalisation: relative to sqrt(L) in the dark (where the eye and a tone curve are most
  // sensitive to noise), to L itself above 1 (bright, often clipped by the display).
  const double norm = L < 1.0 ? std::sqrt(L) : L;
  return diff / (1e-4 + norm);
}

bool AdaptiveSampling::pixelPasses(const Film& film, int x, int y) const {
  return film.converged(x, y) || pixelError(film, x, y) < kScale * threshold_;
}

std::uint64_t AdaptiveSampling::apply(Film& film, std::uint64_t spp, int x0, int y0, int frameWidth, int frameHeight,
                                      const Outside* outside) {
  if (film.checkedAt() >= spp) return 0;
  const int w = film.width(), h = film.height();
  if (frameWidth < 0) frameWidth = x0 + w;
  if (frameHeight < 0) frameHeight = y0 + h;
  const int W = w + 2;
  // Results with a one-pixel apron; frame pixels beyond the film come from `outside`, pixels beyond the
  // frame pass (a border pixel's neighbourhood is what the frame has of it).
  pass_.assign(std::size_t(W) * std::size_t(h + 2), 1);
  for (int y = 0; y < h; ++y)
    for (int x = 0; x < w; ++x) pass_[std::size_t(y + 1) * W + std::size_t(x + 1)] = pixelPasses(film, x, y);
  const auto fromOutside = [&](int ax, int ay) {
    const int fx = x0 + ax - 1, fy = y0 + ay - 1;
    if (fx < 0 || fy < 0 || fx >= frameWidth || fy >= frameHeight) return;
    if (!outside) throw Error("adaptive sampling: a tile's test needs its neighbours' results");
    pass_[std::size_t(ay) * W + std::size_t(ax)] = (*outside)(fx, fy);
  };
  for (int ax = 0; ax < W; ++ax) fromOutside(ax, 0), fromOutside(ax, h + 1);
  for (int ay = 1; ay <= h; ++ay) fromOutside(0, ay), fromOutside(w + 1, ay);
  // The 3x3 dilation of the failing pixels (Cycles filters rows, then columns: the same 3x3 box).
  std::uint64_t newly = 0;
  for (int y = 0; y < h; ++y) {
    const std::uint8_t* r0 = &pass_[std::size_t(y) * W];
    const std::uint8_t* r1 = r0 + W;
    const std::uint8_t* r2 = r1 + W;
    for (int x = 0; x < w; ++x) {
      if (film.converged(x, y)) continue;
      if (r0[x] & r0[x + 1] & r0[x + 2] & r1[x] & r1[x + 1] & r1[x + 2] & r2[x] & r2[x + 1] & r2[x + 2]) {
        film.markConverged(x, y);
        ++newly;
      }
    }
  }
  film.setCheckedAt(spp);
  return newly;
}

std::string AdaptiveSampling::borderResults(const Film& film) const {
  const int w = film.width(), h = film.height();
  std::string bits((2 * std::size_t(w) + 2 * std::size_t(h) + 7) / 8, '\0');
  std::size_t i = 0;
  const auto put = [&](int x, int y) {
    if (pixelPasses(film, x, y)) bits[i / 8] = char(std::uint8_t(bits[i / 8]) | std::uint8_t(1u << (i % 8)));
    ++i;
  };
  for (int x = 0; x < w; ++x) put(x, 0);
  for (int x = 0; x < w; ++x) put(x, h - 1);
  for (int y = 0; y < h; ++y) put(0, y);
  for (int y = 0; y < h; ++y) put(w - 1, y);
  return bits;
}

bool AdaptiveSampling::borderBit(const std::string& bits, int w, int h, int x, int y) {
  std::size_t i;
  if (y == 0) i = std::size_t(x);
  else if (y == h - 1) i = std::size_t(w) + std::size_t(x);
  else if (x == 0) i = 2 * std::size_t(w) + std::size_t(y);
  else if (x == w - 1) i = 2 * std::size_t(w) + std::size_t(h) + std::size_t(y);
  else throw Error("adaptive sampling: pixel (" + std::to_string(x) + ", " + std::to_string(y) + ") is not on the border");
  if (i / 8 >= bits.size()) throw Error("adaptive sampling: border results of the wrong size");
  return (std::uint8_t(bits[i / 8]) >> (i % 8)) & 1u;
}

AdaptiveStats adaptiveStats(const Film& film) {
  const double pixels = double(film.width()) * double(film.height());
  if (!(pixels > 0)) return {};
  return {double(film.totalSamples()) / pixels, double(film.convergedPixels()) / pixels};
}

}  // namespace lucent
