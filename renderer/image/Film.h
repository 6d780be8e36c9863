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
  void set(int x, int y, const Color& c) {
    float* p = &rgb[3 * (std::size_t(y) * width + x)];
    p[0] = c.x, p[1] = c.y, p[2] = c.z;
  }
  std::size_t pixelCount() const { return std::size_t(width) * std::size_t(height); }
  // A black image of the given size.
  static Image make(int w, int h) { return Image{w, h, std::vector<float>(3 * std::size_t(w) * std::size_t(h), 0.f)}; }
};

class Film {
public:
  struct Pixel {
    DVec3 sum{0.0};
    DVec3 sumSq{0.0};
    std::uint64_t n = 0;
  };

  Film() = default;
  Film(int width, int height);  // throws Error for negative or over-limit sizes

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
  Color mean(int x, int y) const;  // zero for a pixel without samples
  std::uint64_t totalSamples() const;

  // CONTRACT §4: sqrt(mean over pixels and channels of var(mean) / (mean^2 + 0.01)).
  double errorEstimate() const;

  void clear();  // keeps the allocation
  void merge(const Film& other);  // adds sums; sizes must match
  Image resolve() const;          // per-pixel mean
  void resolveInto(Image& out) const;  // reuses out's allocation

  // Raw sums, for saving a resumable job and for merging films across processes. Binary, little-endian:
  // header (magic "LUCFILM\0", u32 version, i32 width, i32 height), then per pixel 6 doubles + u64 n.
  // deserialize throws lucent::Error on anything malformed (bad magic/version/size, truncation,
  // non-finite sums).
  std::string serialize() const;
  static Film deserialize(std::string_view bytes);
  static constexpr std::uint32_t kSerialVersion = 1;

private:
  int width_ = 0, height_ = 0;
  std::vector<Pixel> pixels_;
};

}  // namespace lucent
