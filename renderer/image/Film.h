#pragma once
// The accumulation film shared by every mode: 48 bytes a pixel. Sums are double so that 1e7+ samples per
// pixel keep their precision. Films of disjoint sample ranges merge exactly by adding their sums
// (splitting a job across workers), in a fixed (range) order.
//
// The error estimate (CONTRACT §4) needs var(mean) per pixel. With the Owen-scrambled Sobol sampler the
// samples of a pixel are stratified and var(mean) falls faster than 1/n, so the i.i.d. s^2/n from a sum
// of squares overestimates it (16x at 64 spp on the smooth direct-light scene of tests/accuracy).
// Instead the estimate splits aligned power-of-two blocks of sample indices: every block [0, 2^(j+1)) is
// a (0,m,2)-net, and so are its halves [0, 2^j) and the octave [2^j, 2^(j+1)); their difference measures
// the error, and the same split one and two octaves down measures how fast it falls (Film::model in
// Film.cpp, docs/rendering.md). A pixel keeps only what its newest ("live") octave needs: the mean of the
// samples before it (the prefix) and their count. When a pixel moves on to the next octave, the contrast
// of the octave it leaves is computed and added, as a 64.64 fixed-point number, to film-wide per-octave
// sums: integer addition is exact and order-independent, so tiles may fold concurrently (atomics) and the
// film stays bitwise identical for any thread count and any number of workers.
//
// A sum of squares per pixel (the i.i.d. estimate, per-pixel sample variance) is kept only when asked
// (Variance::Keep: raster passes, whose index-less samples need it, the denoiser, tests and comparisons):
// +24 bytes.
//
// Adaptive sampling (renderer/render/AdaptiveSampling.h) marks pixels converged: they take no more
// samples, so pixels hold different counts (each pixel's mean divides by its own). The flag lives in
// the cell's padding (still 48 bytes). A converged pixel's own split term (contrast, below) goes once
// into a film-wide fixed-point sum, frozen with it; from then on the estimate is the mean over pixels of
// their own split terms, frozen or current (Film::model: the folded octaves would mix in pixels that
// have stopped).
//
// Feature layers (the denoiser's guides: what each sample saw at its first non-specular hit) are kept
// only when asked too (keepFeatures(): jobs that denoise): per pixel the sums and sums of squares of the
// seven FeatureSample channels and their means over the samples before the live octave, so the
// denoiser gets the same two halves of the samples for the features as for the colour: +84 bytes.
// Floats: the features only guide the filter, and a float sum of a unit quantity over 2^20 samples is
// still good to ~1e-4.
#include <atomic>
#include <bit>
#include <cstdint>
#include <functional>
#include <memory>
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

// What one camera sample saw at its first non-specular surface (through mirrors and glass): the
// surface's reflectance (albedo, times the specular chain's tint; 1 where the path escaped or met an
// emitter), its shading normal on the side seen (0 where it escaped) and the path length to it (0
// where it escaped).
struct FeatureSample {
  Color albedo{1.f};
  Vec3 normal{0.f};
  float depth = 0.f;
};
inline constexpr int kFeatureChannels = 7;  // albedo rgb, normal xyz, depth

class Film {
public:
  enum class Variance : std::uint8_t { Off, Keep };
  // A read-only view of one pixel's sums (sumSq is zero unless the film keeps sample variance).
  struct Pixel {
    DVec3 sum{0.0};
    DVec3 sumSq{0.0};
    std::uint64_t n = 0;
  };
  // The estimate state of a pixel's live octave [2^live, 2^(live+1)) (live -1: no indexed sample beyond
  // index 0). prefixCount 0: the samples before the live octave are not in this film (a range film), or
  // the octave's contrast is unusable (samples out of order), so it is not folded.
  struct OctaveState {
    int live = -1;
    std::uint32_t prefixCount = 0;
    Color prefixMean{0.f};
  };
  static constexpr int kMaxOctaves = 64;

  Film() = default;
  Film(int width, int height, Variance variance = Variance::Off);  // throws Error for bad sizes
  Film(const Film& other);
  Film& operator=(const Film& other);
  Film(Film&& other) noexcept = default;
  Film& operator=(Film&& other) noexcept = default;
  ~Film() = default;

  int width() const { return width_; }
  int height() const { return height_; }
  bool keepsVariance() const { return variance_; }
  // Starts keeping per-pixel sums of squares (call before adding samples; idempotent).
  void keepSampleVariance();

  // Sample `sampleIndex` (the global sample number within the pixel, as given to the Sampler) of
  // radiance at pixel (x, y). The caller has already rejected non-finite samples. Samples of a pixel
  // arrive in increasing index order within a film (a pass or a range).
  void addSample(int x, int y, const Color& L, std::uint64_t sampleIndex) {
    const std::size_t i = index(x, y);
    Cell& p = cells_[i];
    if (sampleIndex != 0) {  // index 0 belongs to no octave: it is the first half of [0, 2)
      const int j = std::bit_width(sampleIndex) - 1;
      if (j != p.live) enterOctave(p, x, y, j);
    }
    const DVec3 d(L);
    p.sum += d;
    ++p.n;
    if (!sumSq_.empty()) sumSq_[i] += d * d;
  }
  // A sample without a known index: it enters the totals (and the sum of squares) only; a film holding no
  // indexed sample estimates its error as if its samples were independent (s^2 / n, which needs
  // Variance::Keep). For tools, tests and raster passes (their R2 jitter is not a net by power-of-two
  // blocks and shares one shift across all pixels, so the octave split would not measure its error).
  void addSample(int x, int y, const Color& L) {
    const std::size_t i = index(x, y);
    Cell& p = cells_[i];
    const DVec3 d(L);
    p.sum += d;
    ++p.n;
    p.prefixCount = 0;  // mixed into a live octave, it would spoil its contrast
    if (!sumSq_.empty()) sumSq_[i] += d * d;
  }
  // The same with the sample's features (kept when the film keeps them: keepFeatures()). Samples of
  // one film either all carry features or none do.
  void addSample(int x, int y, const Color& L, std::uint64_t sampleIndex, const FeatureSample& f) {
    if (!featuresOn_) return addSample(x, y, L, sampleIndex);
    const std::size_t i = index(x, y);
    Cell& p = cells_[i];
    if (sampleIndex != 0) {
      const int j = std::bit_width(sampleIndex) - 1;
      if (j != p.live) {
        enterOctave(p, x, y, j);
        startFeatureOctave(i);
      }
    }
    const DVec3 d(L);
    p.sum += d;
    ++p.n;
    if (!sumSq_.empty()) sumSq_[i] += d * d;
    FeatureCell& fc = features_[i];
    const float v[kFeatureChannels] = {f.albedo.x, f.albedo.y, f.albedo.z, f.normal.x, f.normal.y, f.normal.z, f.depth};
    for (int k = 0; k < kFeatureChannels; ++k) {
      fc.sum[k] += v[k];
      fc.sumSq[k] += v[k] * v[k];
    }
  }
  Pixel pixel(int x, int y) const;
  // A pixel's feature sums (zero unless the film keeps features); prefix: the mean over the samples
  // before the live octave (meaningful where octaveState().prefixCount > 0).
  struct FeaturePixel {
    float sum[kFeatureChannels] = {};
    float sumSq[kFeatureChannels] = {};
    float prefix[kFeatureChannels] = {};
  };
  FeaturePixel featurePixel(int x, int y) const;
  bool keepsFeatures() const { return featuresOn_; }
  // Starts keeping feature layers (call before adding samples; idempotent).
  void keepFeatures();
  // A hint that pixel (x, y) is about to receive samples (the raster resolve walks tiles row by row, and
  // the film's rows are far apart in memory).
  void prefetchForWrite(int x, int y) const {
    __builtin_prefetch(&cells_[index(x, y)], 1);
  }
  OctaveState octaveState(int x, int y) const;

  // Adaptive sampling. A converged pixel takes no more samples (the tile loop skips it).
  bool converged(int x, int y) const { return cells_[index(x, y)].flags & kConverged; }
  // Marks pixel (x, y) converged and freezes its variance term into the estimate (idempotent).
  void markConverged(int x, int y);
  // Takes over the converged flags of `other` (same size; those it already has stay): the flags of a
  // whole-frame range of a split job, which come from the merged film of the ranges before it.
  void copyConvergenceFrom(const Film& other);
  std::uint64_t convergedPixels() const;
  // The sample count of the last convergence test applied to this film (0: none), so that a test is
  // applied once however the passes are cut.
  std::uint64_t checkedAt() const { return checked_; }
  void setCheckedAt(std::uint64_t spp) {
    checked_ = spp;
    adaptive_ = true;
  }
  bool hasAdaptiveState() const { return adaptive_; }
  Color mean(int x, int y) const;  // zero for a pixel without samples
  std::uint64_t totalSamples() const;
  std::size_t bytesPerPixel() const {
    return sizeof(Cell) + (sumSq_.empty() ? 0 : sizeof(DVec3)) + (featuresOn_ ? sizeof(FeatureCell) : 0);
  }
  // What the film's error model (errorEstimate) says about its two halves (the denoiser's split: the
  // samples before the live octave, A, and those in it, B), as image-wide relative variances: of A's
  // mean, of B's mean, their covariance, and of the whole mean. Stratified (Sobol) halves of a complete
  // power-of-two block are negatively correlated: together they form a better net than either alone.
  // valid false while the film cannot tell (fewer than two samples a pixel).
  struct HalfModel {
    bool valid = false;
    double varA = 0, varB = 0, cov = 0, varMean = 0;
  };
  HalfModel halfModel() const;

  // CONTRACT §4: sqrt(mean over pixels and channels of var(mean) / (mean^2 + 0.01)); infinity while it
  // cannot be estimated (fewer than two samples).
  double errorEstimate() const;
  // The same estimate from the sums of squares, as if the samples were independent (s^2 / n): right for
  // the independent sampler, an overestimate for stratified ones. For comparison (tests, benchmarks);
  // infinity unless the film keeps sample variance.
  double iidErrorEstimate() const;
  // The effective exponent of var(mean) ~ spp^-rate at the current sample count behind errorEstimate()
  // (1 for independent samples, up to 3 for smooth stratified ones); 1 when it cannot be measured.
  double errorRate() const;

  void clear();  // keeps the allocation
  // Copies the pixels [sx, sx + w) x [sy, sy + h) of `src` (sums, octave state, squares and features
  // where both films keep them) to this film's [dx, dx + w) x [dy, dy + h): a frame assembled from the
  // tiles of a split job (the farm's denoiser). The folded octaves are not pixels: adoptFolds() takes
  // another film's.
  void paste(const Film& src, int sx, int sy, int w, int h, int dx, int dy);
  void adoptFolds(const Film& src) { copyFoldsFrom(src); }
  // Adds the samples of `other` (sizes must match). Exact for films of disjoint sample ranges merged in
  // range order where every range after the first lies within one octave (as the Redis scheduler cuts
  // them): the result is then the film of all samples, its error estimate included. Other splits keep
  // the sums exact and lose the octave contrast of the pixels concerned.
  void merge(const Film& other);
  Image resolve() const;               // per-pixel mean
  void resolveInto(Image& out) const;  // reuses out's allocation
  // The means of rows [y0, y1) into rgb (3 floats a pixel), for writing a frame strip by strip.
  void resolveRows(int y0, int y1, float* rgb) const;
  // A preview of at most `maxPixels` pixels: the per-pixel means box-filtered over blocks of k x k film
  // pixels, k the smallest integer that fits (k = 1: resolveInto). Returns k. Reuses out's allocation.
  int resolvePreviewInto(Image& out, std::size_t maxPixels) const;

  // Raw sums, for saving a resumable job and for merging films across processes. Binary, little-endian:
  // header (magic "LUCFILM\0", u32 version, i32 width, i32 height, u8 flags (bit 0: sums of squares,
  // bit 1: adaptive state), u8 count K, K folded octaves (u8 octave, u64 fraction, u64 integer part, u64
  // terms), with bit 1: u64 checked-at spp and the frozen sum (u64 fraction, u64 integer part, u64
  // terms)), then per pixel, with bit 1: u8 pixel flags (bit 0: converged); u32 n and, if n > 0, 3
  // doubles sum, i8 live octave, and if live >= 0 u32 prefix count and, if that is > 0, 3 floats prefix
  // mean; with bit 0, 3 doubles sum of squares. A range film pixel costs 33 bytes (34 with bit 1).
  // deserialize throws lucent::Error on anything malformed (bad magic/version/size, truncation, trailing
  // bytes, non-finite sums, inconsistent octaves); versions 1 and 2 (152-byte films) are rejected.
  std::string serialize() const;
  void serializeInto(std::string& out) const;  // reuses out's allocation
  // The same bytes without holding them all: handed to `sink` in pieces of at most `chunkBytes` (at least
  // one header and one pixel), written through `buffer` (reused; grown to chunkBytes). For checkpoints of
  // big films: a 4K film serializes to ~370 MB, which a whole-buffer copy would add to the job's memory.
  void serializeTo(const std::function<void(std::string_view)>& sink, std::string& buffer,
                   std::size_t chunkBytes = std::size_t(1) << 20) const;
  std::size_t serializedSize() const;  // the length of serialize()
  static Film deserialize(std::string_view bytes);
  static constexpr std::uint32_t kSerialVersion = 3;

private:
  struct Cell {                       // 48 bytes
    DVec3 sum{0.0};                   // 24
    std::uint32_t n = 0;              // 4: a pixel never holds 2^32 samples (spp is a 32-bit int)
    std::uint32_t prefixCount = 0;    // 4: samples before the live octave
    float prefix[3] = {0.f, 0.f, 0.f};  // 12: their mean
    std::int8_t live = -1;            // the live octave
    std::uint8_t flags = 0;           // kConverged (in what was padding)
  };
  static constexpr std::uint8_t kConverged = 1;
  static_assert(sizeof(Cell) == 48);
  struct FeatureCell {  // 84 bytes
    float sum[kFeatureChannels] = {};
    float sumSq[kFeatureChannels] = {};
    float prefix[kFeatureChannels] = {};
  };
  // Folded contrasts of one octave: sum over pixels and channels of the relative squared half-block
  // difference in 64.64 fixed point (lo: fraction, hi: integer part), and the number of terms.
  struct Fold {
    std::atomic<std::uint64_t> lo{0}, hi{0}, terms{0};
  };
  static constexpr int kStripes = 16;  // folds are striped by tile to keep threads off one cache line
  struct Folds {
    Fold f[kStripes][kMaxOctaves];
  };
  struct Model {
    double variance = 0;  // relative var(mean), averaged over pixels and channels; < 0: unknown
    double rate = 1;
    // The terms behind variance: var(mean of n) = u (N/n) + w (N/n)^3 at the net size N, and the
    // partial next block's sample count r (0: the block is complete).
    double u = 0, w = 0, N = 0, r = 0;
  };
  Model model() const;
  Model activeModel() const;  // the octave model, of the pixels not converged
  void enterOctave(Cell& p, int x, int y, int j);  // the cold part of addSample
  static void startOctave(Cell& p, int j);
  void startFeatureOctave(std::size_t i) {  // the features' prefix follows the colour's (startOctave)
    const Cell& p = cells_[i];
    FeatureCell& fc = features_[i];
    const float inv = p.n ? 1.f / float(p.n) : 0.f;
    for (int k = 0; k < kFeatureChannels; ++k) fc.prefix[k] = fc.sum[k] * inv;
  }
  void fold(int octave, double contrast, int x, int y);
  double foldedLevel(int octave, std::uint64_t& terms) const;  // the mean term of a folded octave
  static double contrast(const Cell& p);  // sum over channels of the live octave's relative split term
  void copyFoldsFrom(const Film& other);
  void freeze(Cell& p);  // sets the flag and adds the pixel's split term to frozen_
  struct SerialHeader;  // serialization: the header, then pixel by pixel into a buffer of enough room
  SerialHeader serialHeader() const;
  std::size_t serializedSize(const SerialHeader& h) const;
  char* writeHeader(const SerialHeader& h, char* at) const;
  char* writePixel(std::size_t i, char* at) const;

  int width_ = 0, height_ = 0;
  bool variance_ = false;
  std::size_t index(int x, int y) const { return std::size_t(y) * std::size_t(width_) + std::size_t(x); }
  std::vector<Cell> cells_;
  std::vector<DVec3> sumSq_;  // empty unless Variance::Keep
  std::vector<FeatureCell> features_;  // empty unless keepFeatures()
  bool featuresOn_ = false;
  std::unique_ptr<Folds> folds_;
  // Adaptive sampling: the frozen split terms of converged pixels (sum over pixels and channels, 64.64
  // fixed point, as the folds) and the last test applied.
  // Written by one thread at a time (the test runs between passes), so plain integers.
  struct Frozen {
    std::uint64_t lo = 0, hi = 0, terms = 0;
  };
  Frozen frozen_;
  std::uint64_t checked_ = 0;
  bool adaptive_ = false;
};

}  // namespace lucent
