#pragma once
// The accumulation film shared by every mode. Sums are double so that 1e7+ samples per pixel keep their
// precision. Films of disjoint sample ranges merge exactly by adding their sums (splitting a job across
// workers).
//
// The error estimate (CONTRACT §4) needs var(mean) per pixel. With the Owen-scrambled Sobol sampler the
// samples of a pixel are stratified and var(mean) falls faster than 1/n, so the i.i.d. s^2/n from the
// sum of squares overestimates it (16x at 64 spp on the smooth direct-light scene of tests/accuracy).
// Instead each pixel also keeps the sums of its three newest sample-index octaves [2^j, 2^(j+1)): every
// aligned power-of-two block of Sobol indices is a (0,m,2)-net, so the last complete block [0, N) splits
// into two half-size nets [0, N/2) and [N/2, N) whose difference measures the error, and the same split
// of the first half (and of its first half) measures how fast it falls (see Film::model in Film.cpp,
// docs/rendering.md). An octave sum is a pure function of the samples' indices, so octave sums of
// disjoint sample ranges add exactly too.
#include <bit>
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
  // The sums of one octave of sample indices [2^index, 2^(index+1)) of a pixel (index -1: unused slot).
  struct Octave {
    DVec3 sum{0.0};
    std::uint32_t n = 0;  // an octave of a pixel never holds 2^32 samples (spp is a 32-bit int)
    std::int32_t index = -1;
  };
  // Octave j lives in slot j % kOctaves; a slot keeps the newest octave it has seen.
  static constexpr int kOctaves = 3;
  struct Pixel {
    DVec3 sum{0.0};
    DVec3 sumSq{0.0};
    std::uint64_t n = 0;
    Octave octave[kOctaves];
  };

  Film() = default;
  Film(int width, int height);  // throws Error for negative or over-limit sizes

  int width() const { return width_; }
  int height() const { return height_; }

  // Sample `sampleIndex` (the global sample number within the pixel, as given to the Sampler) of
  // radiance at pixel (x, y). The caller has already rejected non-finite samples. Samples of a pixel
  // arrive in increasing index order within a film (a pass or a range); a sample of an octave older than
  // the three kept ones only enters the totals.
  void addSample(int x, int y, const Color& L, std::uint64_t sampleIndex) {
    Pixel& p = pixels_[std::size_t(y) * width_ + x];
    const DVec3 d(L);
    p.sum += d;
    p.sumSq += d * d;
    ++p.n;
    if (sampleIndex == 0) return;  // index 0 belongs to no octave: it is the first half of [0, 2)
    const int j = std::bit_width(sampleIndex) - 1;
    Octave& o = p.octave[j % kOctaves];
    if (o.index == j) {
      o.sum += d;
      ++o.n;
    } else if (o.index < j) {
      o = Octave{d, 1, j};
    }
  }
  // A sample without a known index: it enters the totals only, and a film holding no indexed sample
  // estimates its error as if its samples were independent (s^2 / n). For tools, tests and raster passes
  // (their R2 jitter is not a net by power-of-two blocks and shares one shift across all pixels, so the
  // octave split would not measure its error).
  void addSample(int x, int y, const Color& L) {
    Pixel& p = pixels_[std::size_t(y) * width_ + x];
    const DVec3 d(L);
    p.sum += d;
    p.sumSq += d * d;
    ++p.n;
  }
  Pixel& pixel(int x, int y) { return pixels_[std::size_t(y) * width_ + x]; }
  const Pixel& pixel(int x, int y) const { return pixels_[std::size_t(y) * width_ + x]; }
  Color mean(int x, int y) const;  // zero for a pixel without samples
  std::uint64_t totalSamples() const;

  // CONTRACT §4: sqrt(mean over pixels and channels of var(mean) / (mean^2 + 0.01)); infinity while it
  // cannot be estimated (fewer than two samples).
  double errorEstimate() const;
  // The same estimate from the sums of squares, as if the samples were independent (s^2 / n): right for
  // the independent sampler, an overestimate for stratified ones. For comparison (tests, benchmarks).
  double iidErrorEstimate() const;
  // The effective exponent of var(mean) ~ spp^-rate at the current sample count behind errorEstimate()
  // (1 for independent samples, up to 3 for smooth stratified ones); 1 when it cannot be measured.
  double errorRate() const;

  void clear();  // keeps the allocation
  void merge(const Film& other);  // adds sums; sizes must match
  Image resolve() const;          // per-pixel mean
  void resolveInto(Image& out) const;  // reuses out's allocation

  // Raw sums, for saving a resumable job and for merging films across processes. Binary, little-endian:
  // header (magic "LUCFILM\0", u32 version, i32 width, i32 height), then per pixel 6 doubles + u64 n,
  // a u8 slot mask (bit k: slot k used; bit 3 + k: its sums equal the pixel's totals) and per used slot
  // an i8 octave index followed, unless bit 3 + k, by 3 doubles + u32 n. A range film whose samples all
  // lie in one octave (any range of >= 4 spp after the first) so costs 58 bytes per pixel instead of the
  // 152 in memory. deserialize throws lucent::Error on anything malformed (bad magic/version/size,
  // truncation, trailing bytes, non-finite sums, inconsistent octaves); version 1 (no octave sums) is
  // rejected: its error estimate cannot be continued.
  std::string serialize() const;
  void serializeInto(std::string& out) const;  // reuses out's allocation
  static Film deserialize(std::string_view bytes);
  static constexpr std::uint32_t kSerialVersion = 2;

private:
  struct Model {
    double variance = 0;  // relative var(mean), averaged over pixels and channels; < 0: unknown
    double rate = 1;
  };
  Model model() const;

  int width_ = 0, height_ = 0;
  std::vector<Pixel> pixels_;
};

}  // namespace lucent
