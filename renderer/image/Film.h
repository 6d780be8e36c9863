#pragma once
// The accumulation film shared by every mode. Sums are double so that 1e7+ samples per pixel keep their
// precision; sums of squares give the per-pixel variance of the mean for the job's error estimate.
// Films of disjoint sample ranges merge exactly by adding their sums (splitting a job across workers).
#include <cstdint>
#include <string>
#include <string_view>
#include <vector>

#include "renderer/core/Math.h"

namespace lucent {

struct Image {
  int width = 0, height = 0;
  std::vector<float> rgb;  // linear, row 0 = top, 3 floats per pixel
  Color at(int x, int y) const {
    const float* p = &rgb[3 * (std::size_t(y) * width + x)];
    return {p[0], p[1], p[2]};
  }
};

class Film {
public:
  struct Pixel {
    DVec3 sum{0.0};
    DVec3 sumSq{0.0};
    std::uint64_t n = 0;
  };

  Film() = default;
  Film(int width, int height);

  int width() const { return width_; }
  int height() const { return height_; }

  // One sample of radiance at pixel (x, y). The caller has already rejected non-finite samples.
  void addSample(int x, int y, const Color& L) {
    Pixel& p = pixels_[std::size_t(y) * width_ + x];
    DVec3 d(L);
    p.sum += d;
    p.sumSq += d * d;
    ++p.n;
  }
  Pixel& pixel(int x, int y) { return pixels_[std::size_t(y) * width_ + x]; }
  const Pixel& pixel(int x, int y) const { return pixels_[std::size_t(y) * width_ + x]; }
  Color mean(int x, int y) const;

  // CONTRACT §4: sqrt(mean over pixels and channels of var(mean) / (mean^2 + 0.01)).
  double errorEstimate() const;

  void clear();  // keeps the allocation
  void merge(const Film& other);  // adds sums; sizes must match
  Image resolve() const;          // per-pixel mean
  void resolveInto(Image& out) const;  // reuses out's allocation

  // Raw sums, for saving a resumable job and for merging films across processes.
  std::string serialize() const;
  static Film deserialize(std::string_view bytes);

private:
  int width_ = 0, height_ = 0;
  std::vector<Pixel> pixels_;
};

}  // namespace lucent
