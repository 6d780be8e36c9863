#include "renderer/image/Film.h"

#include <algorithm>
#include <bit>
#include <cmath>
#include <cstring>
#include <limits>

#include "renderer/core/Error.h"
#include "renderer/core/Limits.h"

namespace lucent {

namespace {

static_assert(std::endian::native == std::endian::little, "Film serialization assumes little-endian");
constexpr char kMagic[8] = {'L', 'U', 'C', 'F', 'I', 'L', 'M', '\0'};
constexpr std::size_t kHeaderBytes = sizeof(kMagic) + 4 + 4 + 4 + 1 + 1;
constexpr std::size_t kFoldBytes = 1 + 8 + 8 + 8;
constexpr std::size_t kPixelMinBytes = 4;
constexpr std::size_t kSumsBytes = 3 * sizeof(double);
constexpr std::size_t kFeatureBytes = 2 * kFeatureChannels * sizeof(float);  // sums and sums of squares
constexpr std::size_t kFeaturePrefixBytes = kFeatureChannels * sizeof(float);
// A pixel at its largest: adaptive flags, count, sums, live octave, prefix count and mean, sums of
// squares, feature layers.
constexpr std::size_t kPixelMaxBytes =
    1 + 4 + kSumsBytes + 1 + 4 + 3 * sizeof(float) + kSumsBytes + kFeatureBytes + kFeaturePrefixBytes;
constexpr std::size_t kAdaptiveHeaderBytes = 4 * 8;  // checked-at spp, frozen sum (fraction, integer, terms)
constexpr std::uint8_t kFlagVariance = 1, kFlagAdaptive = 2, kFlagFeatures = 4;
// A pixel's folded contrast is at most this (a relative variance of 2.7e11, far beyond any useful
// estimate): 2^24 pixels of it still fit the 64-bit integer part of the fixed-point sums.
constexpr double kMaxContrast = 274877906944.0;  // 2^38
using u128 = unsigned __int128;

// A contrast as 64.64 fixed point: integer addition of these is exact and order-independent.
struct Fixed {
  std::uint64_t hi, lo;
};
Fixed toFixed(double c) {
  if (!(c >= 0.0)) c = 0.0;  // cannot happen for finite sums; never poison the sums
  c = std::min(c, kMaxContrast);
  const double whole = std::floor(c);
  return {std::uint64_t(whole), std::uint64_t(std::ldexp(c - whole, 64))};  // c - whole < 1: below 2^64
}

void checkSize(int width, int height) {
  if (width < 0 || height < 0 || width > limits::kMaxFilmDimension || height > limits::kMaxFilmDimension ||
      std::int64_t(width) * height > limits::kMaxPixels)
    throw Error("film size " + std::to_string(width) + "x" + std::to_string(height) + " out of range");
}

struct Writer {
  char* p;
  template <typename T>
  void put(const T& v) {
    std::memcpy(p, &v, sizeof(T));
    p += sizeof(T);
  }
};

template <typename T>
T get(std::string_view bytes, std::size_t& at) {
  if (bytes.size() - at < sizeof(T)) throw Error("film data: truncated");
  T v;
  std::memcpy(&v, bytes.data() + at, sizeof(T));
  at += sizeof(T);
  return v;
}

}  // namespace

Film::Film(int width, int height, Variance variance)
    : width_(width), height_(height), variance_(variance == Variance::Keep) {
  checkSize(width, height);
  cells_.resize(std::size_t(width) * std::size_t(height));
  if (variance_) sumSq_.assign(cells_.size(), DVec3(0.0));
  folds_ = std::make_unique<Folds>();
}

Film::Film(const Film& other)
    : width_(other.width_), height_(other.height_), variance_(other.variance_), cells_(other.cells_),
      sumSq_(other.sumSq_), frozen_(other.frozen_), checked_(other.checked_), adaptive_(other.adaptive_),
      features_(other.features_), featuresOn_(other.featuresOn_) {
  copyFoldsFrom(other);
}

Film& Film::operator=(const Film& other) {
  if (this == &other) return *this;
  width_ = other.width_;
  height_ = other.height_;
  variance_ = other.variance_;
  cells_ = other.cells_;  // reuses the allocation when the size matches
  sumSq_ = other.sumSq_;
  frozen_ = other.frozen_;
  checked_ = other.checked_;
  adaptive_ = other.adaptive_;
  features_ = other.features_;
  featuresOn_ = other.featuresOn_;
  copyFoldsFrom(other);
  return *this;
}

void Film::copyFoldsFrom(const Film& other) {
  if (!other.folds_) {
    folds_.reset();
    return;
  }
  if (!folds_) folds_ = std::make_unique<Folds>();
  for (int s = 0; s < kStripes; ++s)
    for (int j = 0; j < kMaxOctaves; ++j) {
      const Fold& a = other.folds_->f[s][j];
      Fold& b = folds_->f[s][j];
      b.lo.store(a.lo.load(std::memory_order_relaxed), std::memory_order_relaxed);
      b.hi.store(a.hi.load(std::memory_order_relaxed), std::memory_order_relaxed);
      b.terms.store(a.terms.load(std::memory_order_relaxed), std::memory_order_relaxed);
    }
}

void Film::keepSampleVariance() {
  if (variance_) return;
  variance_ = true;
  sumSq_.assign(cells_.size(), DVec3(0.0));
}

void Film::keepFeatures() {
  if (featuresOn_) return;
  featuresOn_ = true;
  features_.assign(cells_.size(), FeatureCell{});
}

Film::FeaturePixel Film::featurePixel(int x, int y) const {
  FeaturePixel out;
  if (!featuresOn_) return out;
  const FeatureCell& f = features_[index(x, y)];
  std::memcpy(out.sum, f.sum, sizeof(out.sum));
  std::memcpy(out.sumSq, f.sumSq, sizeof(out.sumSq));
  std::memcpy(out.prefix, f.prefix, sizeof(out.prefix));
  return out;
}

Film::Pixel Film::pixel(int x, int y) const {
  const std::size_t i = index(x, y);
  const Cell& p = cells_[i];
  return {p.sum, sumSq_.empty() ? DVec3(0.0) : sumSq_[i], p.n};
}

Film::OctaveState Film::octaveState(int x, int y) const {
  const Cell& p = cells_[index(x, y)];
  return {p.live, p.prefixCount, Color(p.prefix[0], p.prefix[1], p.prefix[2])};
}

void Film::freeze(Cell& p) {
  p.flags |= kConverged;
  adaptive_ = true;
  // A pixel the test could judge has a split (the test needs one); one without (a merge of an empty
  // pixel) stays out of the estimate.
  if (!(p.live >= 0 && p.prefixCount > 0 && p.n > p.prefixCount)) return;
  const Fixed f = toFixed(contrast(p));
  const std::uint64_t old = frozen_.lo;
  frozen_.lo += f.lo;
  frozen_.hi += f.hi + (frozen_.lo < old ? 1 : 0);
  frozen_.terms += 3;
}

void Film::markConverged(int x, int y) {
  Cell& p = cells_[index(x, y)];
  if (!(p.flags & kConverged)) freeze(p);
}

void Film::copyConvergenceFrom(const Film& other) {
  if (other.width_ != width_ || other.height_ != height_) throw Error("film: convergence flags of another size");
  for (std::size_t i = 0; i < cells_.size(); ++i) cells_[i].flags |= other.cells_[i].flags & kConverged;
  adaptive_ = adaptive_ || other.adaptive_;
  checked_ = std::max(checked_, other.checked_);
}

std::uint64_t Film::convergedPixels() const {
  std::uint64_t n = 0;
  for (const Cell& p : cells_) n += (p.flags & kConverged) != 0;
  return n;
}

Color Film::mean(int x, int y) const {
  const Cell& p = cells_[index(x, y)];
  if (p.n == 0) return Color(0.f);
  return Color(p.sum / double(p.n));
}

std::uint64_t Film::totalSamples() const {
  std::uint64_t n = 0;
  for (const Cell& p : cells_) n += p.n;
  return n;
}

double Film::iidErrorEstimate() const {
  // Per pixel and channel: the sample variance s^2 = (sumSq - sum^2/n) / (n - 1), the variance of the
  // mean s^2 / n, relative to mean^2 + 0.01 (the 0.01 keeps black pixels from dominating). Pixels with
  // fewer than two samples have no variance estimate and are left out; with none left the error is
  // unknown and reported as infinity.
  if (!variance_) return std::numeric_limits<double>::infinity();
  double acc = 0.0;
  std::size_t terms = 0;
  for (std::size_t i = 0; i < cells_.size(); ++i) {
    const Cell& p = cells_[i];
    if (p.n < 2) continue;
    const double n = double(p.n);
    for (int c = 0; c < 3; ++c) {
      const double m = p.sum[c] / n;
      const double s2 = std::max(0.0, (sumSq_[i][c] - p.sum[c] * m) / (n - 1.0));
      acc += (s2 / n) / (m * m + 0.01);
    }
    terms += 3;
  }
  if (terms == 0) return std::numeric_limits<double>::infinity();
  return std::sqrt(acc / double(terms));
}

// The split of a pixel's samples [0, N) into the prefix [0, N/2) (count n1, mean a) and its live octave
// [N/2, N) (count n2, mean b), summed over channels: (a - b)^2 n1 n2 / n^2 / (mean^2 + 0.01). For parts
// whose means have the same distribution (the two aligned halves of a power-of-two block of Sobol
// indices, or any two sets of independent samples) E[(a - b)^2] / 4 = var(half mean) - var(whole mean):
// exactly var(mean) for independent samples, (2^rate - 1) var(mean) when var(mean) ~ n^-rate. The weight
// n1 n2 / n^2 is 1/4 for equal halves and keeps the independent case exact when a dropped (NaN) sample
// makes them unequal.
double Film::contrast(const Cell& p) {
  const double n = double(p.n), n1 = double(p.prefixCount), n2 = n - n1;
  const double w = n1 * n2 / (n * n);
  double acc = 0.0;
  for (int c = 0; c < 3; ++c) {
    const double a = double(p.prefix[c]);
    const double b = (p.sum[c] - n1 * a) / n2;
    const double m = p.sum[c] / n;
    const double d = a - b;
    acc += d * d * w / (m * m + 0.01);
  }
  return acc;
}

void Film::startOctave(Cell& p, int j) {
  p.live = std::int8_t(j);
  p.prefixCount = p.n;
  const double inv = p.n ? 1.0 / double(p.n) : 0.0;
  for (int c = 0; c < 3; ++c) p.prefix[c] = float(p.sum[c] * inv);
}

void Film::enterOctave(Cell& p, int x, int y, int j) {
  if (j < p.live) {
    // Out of order (an older octave after a newer one): the live octave's contrast would mix them.
    p.prefixCount = 0;
    return;
  }
  // The pixel leaves octave p.live: its block [0, 2^(live+1)) is complete (as complete as its samples
  // get), and its contrast goes into the film-wide sums of that octave.
  if (p.live >= 0 && p.prefixCount > 0 && p.n > p.prefixCount) fold(p.live, contrast(p), x, y);
  startOctave(p, j);
}

void Film::fold(int octave, double c, int x, int y) {
  const Fixed fixed = toFixed(c);
  const std::uint64_t hi = fixed.hi, lo = fixed.lo;
  // Tiles of 16x16 (renderer/core/Parallel.h) on neighbouring stripes; any stripe gives the same sums.
  const int s = ((x >> 4) + 5 * (y >> 4)) & (kStripes - 1);
  Fold& f = folds_->f[s][octave];
  const std::uint64_t old = f.lo.fetch_add(lo, std::memory_order_relaxed);
  const std::uint64_t carry = old + lo < old ? 1 : 0;
  f.hi.fetch_add(hi + carry, std::memory_order_relaxed);
  f.terms.fetch_add(3, std::memory_order_relaxed);
}

namespace {
// The exact 128-bit sum of a fold over all stripes (the carry of each 64-bit part is in its own hi).
template <typename Folds>
u128 foldTotal(const Folds& folds, int stripes, int octave, std::uint64_t& terms) {
  u128 total = 0;
  terms = 0;
  for (int s = 0; s < stripes; ++s) {
    const auto& f = folds.f[s][octave];
    total += (u128(f.hi.load(std::memory_order_relaxed)) << 64) + u128(f.lo.load(std::memory_order_relaxed));
    terms += f.terms.load(std::memory_order_relaxed);
  }
  return total;
}
}  // namespace

double Film::foldedLevel(int octave, std::uint64_t& terms) const {
  terms = 0;
  if (!folds_ || octave < 0 || octave >= kMaxOctaves) return 0.0;
  const u128 total = foldTotal(*folds_, kStripes, octave, terms);
  if (terms == 0) return 0.0;
  return std::ldexp(double(total), -64) / double(terms);
}

Film::Model Film::model() const {
  if (frozen_.terms == 0) return activeModel();
  // Once adaptive sampling has converged pixels, the octave model no longer fits: the folded octaves
  // hold the contrasts of pixels that have since stopped, and the pixels still sampling are the noisy
  // ones, so their finer levels would be understated (measured: 0.5x the variance of the pixels still
  // sampling on a film of independent samples). Each pixel then counts with its own split term instead:
  // the converged ones with the term frozen when they stopped, the others with their current one. Exact
  // for independent samples; for stratified ones an overestimate, by up to 7x in variance where smooth.
  const double frozen = std::ldexp(double((u128(frozen_.hi) << 64) + u128(frozen_.lo)), -64);
  double acc = 0.0;
  std::uint64_t terms = 0;
  for (const Cell& p : cells_)
    if (!(p.flags & kConverged) && p.live >= 0 && p.prefixCount > 0 && p.n > p.prefixCount)
      acc += contrast(p), terms += 3;
  return {(frozen + acc) / double(frozen_.terms + terms), 1.0};
}

Film::Model Film::activeModel() const {
  // The newest octave present in any pixel still sampling, and how many of its samples the fullest holds.
  int top = -1;
  for (const Cell& p : cells_)
    if (p.n && !(p.flags & kConverged)) top = std::max<int>(top, p.live);
  if (top < 0) return {-1.0, 1.0};  // no indexed sample beyond index 0: see errorEstimate()
  std::uint64_t topCount = 0;
  for (const Cell& p : cells_)
    if (p.live == top && !(p.flags & kConverged)) topCount = std::max<std::uint64_t>(topCount, p.n - p.prefixCount);
  // The last complete power-of-two block [0, N) is the net the estimate is about; a partial newest
  // octave [N, N + r) is the start of the next block, modelled below.
  const bool complete = top >= 63 || topCount >= (std::uint64_t(1) << top);
  const int split = complete ? top : top - 1;  // [0, N) = [0, 2^split) + octave `split`
  if (split < 0) return {-1.0, 1.0};           // only index 0 and part of octave 0
  // Level k splits [0, N / 2^k) into [0, N / 2^(k+1)) and octave split - k: the Haar contrasts of the
  // first block at each scale, uncorrelated with each other for independent samples. The octave a pixel
  // still lives in is measured now; the ones it has left were folded when it left them (relative to the
  // pixel's mean at that time). A pixel without the octave (every sample of it dropped as NaN, or a tile
  // of a pass cut short, which render() never estimates) stays out of that level.
  constexpr int kLevels = 3;
  const int levels = std::min(kLevels, split + 1);  // level k needs octave split - k >= 0
  double D[kLevels];
  int used = 0;
  for (int k = 0; k < levels; ++k) {
    std::uint64_t terms = 0;
    double value = 0.0;
    if (k == 0 && complete) {
      double acc = 0.0;
      for (const Cell& p : cells_)
        if (p.live == top && p.prefixCount > 0 && p.n > p.prefixCount && !(p.flags & kConverged))
          acc += contrast(p), terms += 3;
      if (terms) value = acc / double(terms);
    } else {
      value = foldedLevel(split - k, terms);
    }
    if (terms == 0) break;
    D[used++] = value;
  }
  if (used == 0) return {-1.0, 1.0};
  // The model: var(mean of n) = u (N/n) + w (N/n)^3 at the net size N. Padded Owen-scrambled Sobol
  // integrates what each 2D pair of dimensions contributes on its own as a (0,m,2)-net (n^-3 when it is
  // smooth), while what couples the pairs converges as independent samples (n^-1). Level k measures
  // D_k = V(N / 2^(k+1)) - V(N / 2^k) = 2^k u + 7 8^k w; V(N) = u + w. With two levels,
  // V(N) = D_0 - (D_1 - 2 D_0) / 7, between D_0 / 7 (all stratified) and D_0 (all independent: also
  // where D_1 < 2 D_0, which is noise); a third level is fitted by least squares and lowers the noise
  // (each level has one degree of freedom per pixel and channel). Why not a power law fitted to the
  // same numbers: the stratified part fades first, so the rate measured a level down overstates the
  // current one (0.48-0.74x underestimates at 16 spp on four example scenes); this model, and n^-3 for the
  // stratified part (the steepest), err on the safe side.
  double u = D[0], w = 0.0;
  if (used >= 2 && D[0] > 0) {
    w = D[0] * std::clamp((D[1] / D[0] - 2.0) / 42.0, 0.0, 1.0 / 7.0);
    u = D[0] - 7.0 * w;
  }
  if (used >= 3 && D[0] > 0) {
    // Weighted least squares, each level weighted by its expected relative noise (the two-level fit's
    // prediction), over u, w >= 0.
    double wt[kLevels], a[kLevels], b[kLevels];
    for (int k = 0; k < used; ++k) {
      a[k] = std::exp2(double(k));
      b[k] = 7.0 * std::exp2(3.0 * k);
      const double pred = std::max(a[k] * u + b[k] * w, 1e-12 * D[0]);
      wt[k] = 1.0 / (pred * pred);
    }
    double saa = 0, sab = 0, sbb = 0, sad = 0, sbd = 0;
    for (int k = 0; k < used; ++k) {
      saa += wt[k] * a[k] * a[k], sab += wt[k] * a[k] * b[k], sbb += wt[k] * b[k] * b[k];
      sad += wt[k] * a[k] * D[k], sbd += wt[k] * b[k] * D[k];
    }
    const double det = saa * sbb - sab * sab;
    double fu = det > 0 ? (sad * sbb - sbd * sab) / det : -1.0, fw = det > 0 ? (saa * sbd - sab * sad) / det : -1.0;
    if (!(fu >= 0) || !(fw >= 0)) {
      // On the boundary: the better of one component alone.
      const double onlyU = std::max(0.0, sad / saa), onlyW = std::max(0.0, sbd / sbb);
      double ru = 0, rw = 0;
      for (int k = 0; k < used; ++k)
        ru += wt[k] * (D[k] - a[k] * onlyU) * (D[k] - a[k] * onlyU), rw += wt[k] * (D[k] - b[k] * onlyW) * (D[k] - b[k] * onlyW);
      fu = ru <= rw ? onlyU : 0.0;
      fw = ru <= rw ? 0.0 : onlyW;
    }
    u = fu, w = fw;
  }
  double variance = u + w;
  // The effective exponent var ~ n^-rate between N/2 and N.
  const double rate = variance > 0 ? std::log2((2.0 * u + 8.0 * w) / variance) : 1.0;
  Model out{0, rate, u, w, std::exp2(double(split + 1)), complete ? 0.0 : double(topCount)};
  if (!complete) {
    // [0, N) plus the first r samples of the next block, taken as independent of each other, the r
    // samples modelled as a net of their size, and the mean of all as their count-weighted average.
    // Conservative: the r samples are correlated with the N (the full block of 2N does better, and the
    // estimate drops when it completes).
    const double N = std::exp2(double(split + 1)), r = double(topCount);
    const double vR = u * (N / r) + w * std::pow(N / r, 3.0);
    variance = (N * N * variance + r * r * vR) / ((N + r) * (N + r));
  }
  out.variance = variance;
  return out;
}

Film::HalfModel Film::halfModel() const {
  const Model m = model();
  HalfModel h;
  if (m.variance < 0 || !(m.N > 0)) return h;
  h.valid = true;
  h.varMean = m.variance;
  if (m.r == 0) {
    // A = [0, N/2), B = [N/2, N): each a net of N/2, V(N/2) = 2u + 8w; the whole V(N) = u + w, so
    // cov = 2 V(N) - V(N/2) = -6w (with independent samples, w = 0, the halves are independent).
    h.varA = h.varB = 2.0 * m.u + 8.0 * m.w;
    h.cov = -6.0 * m.w;
  } else {
    // A = [0, N) complete, B = the r samples of the next block so far, taken as independent of A (as
    // model() does).
    const double q = m.N / m.r;
    h.varA = m.u + m.w;
    h.varB = m.u * q + m.w * q * q * q;
    h.cov = 0.0;
  }
  return h;
}

double Film::errorEstimate() const {
  const Model m = model();
  // Without indexed samples (only the index-less addSample, or only sample 0) the samples can only be
  // taken as independent: that also gives infinity for fewer than two samples per pixel.
  if (m.variance < 0) return iidErrorEstimate();
  return std::sqrt(m.variance);
}

double Film::errorRate() const { return model().rate; }

void Film::clear() {
  std::fill(cells_.begin(), cells_.end(), Cell{});
  frozen_ = {};
  checked_ = 0;
  adaptive_ = false;
  std::fill(sumSq_.begin(), sumSq_.end(), DVec3(0.0));
  std::fill(features_.begin(), features_.end(), FeatureCell{});
  if (folds_)
    for (auto& stripe : folds_->f)
      for (Fold& f : stripe) {
        f.lo.store(0, std::memory_order_relaxed);
        f.hi.store(0, std::memory_order_relaxed);
        f.terms.store(0, std::memory_order_relaxed);
      }
}

void Film::paste(const Film& src, int sx, int sy, int w, int h, int dx, int dy) {
  if (w <= 0 || h <= 0) return;
  if (sx < 0 || sy < 0 || dx < 0 || dy < 0 || sx + w > src.width_ || sy + h > src.height_ || dx + w > width_ ||
      dy + h > height_)
    throw Error("film paste: rectangle outside a film");
  for (int y = 0; y < h; ++y) {
    const std::size_t s = src.index(sx, sy + y), d = index(dx, dy + y);
    std::copy_n(src.cells_.begin() + std::ptrdiff_t(s), w, cells_.begin() + std::ptrdiff_t(d));
    if (variance_ && src.variance_) std::copy_n(src.sumSq_.begin() + std::ptrdiff_t(s), w, sumSq_.begin() + std::ptrdiff_t(d));
    if (featuresOn_ && src.featuresOn_)
      std::copy_n(src.features_.begin() + std::ptrdiff_t(s), w, features_.begin() + std::ptrdiff_t(d));
  }
}

void Film::merge(const Film& other) {
  if (other.width_ != width_ || other.height_ != height_)
    throw Error("film merge: size " + std::to_string(other.width_) + "x" + std::to_string(other.height_) +
                " does not match " + std::to_string(width_) + "x" + std::to_string(height_));
  if (other.variance_ != variance_) {
    if (!variance_ && totalSamples() == 0) {
      keepSampleVariance();  // an empty film takes on the kind of the first film merged into it
    } else if (variance_) {
      variance_ = false;  // the other's samples have no squares: the sums of squares would be wrong
      sumSq_ = {};
    }
  }
  // Features the same way: an empty film takes them on; a film whose other part lacks them drops them.
  if (other.featuresOn_ != featuresOn_) {
    if (!featuresOn_ && totalSamples() == 0) {
      keepFeatures();
    } else if (featuresOn_) {
      featuresOn_ = false;
      features_ = {};
    }
  }
  // Converged flags: a pixel the other film has converged converges here with the samples this film
  // holds (a whole-frame range of a split job skipped it: the merged film before the range is the state
  // its test saw).
  for (std::size_t i = 0; i < cells_.size(); ++i) {
    Cell& a = cells_[i];
    const Cell& b = other.cells_[i];
    const bool converges = (b.flags & kConverged) && !(a.flags & kConverged);
    if (b.n == 0) {
      if (converges) freeze(a);
      continue;
    }
    if (a.n == 0) {
      const std::uint8_t flags = a.flags;
      a = b;  // b's frozen term, if it has one, comes with its frozen sums below
      a.flags |= flags;
      if (featuresOn_) features_[i] = other.features_[i];
    } else {
      if (std::uint64_t(a.n) + b.n > std::numeric_limits<std::uint32_t>::max())
        throw Error("film merge: a pixel would hold 2^32 samples or more");
      // In range order, every range after the first lies in one octave (prefix count 0): the pixel
      // moves on to that octave exactly as addSample would, or continues its live one. Anything else
      // (ranges across octaves, out of order) keeps the sums and drops the live octave's contrast.
      if (b.live > a.live) {
        const int x = int(i % std::size_t(width_)), y = int(i / std::size_t(width_));
        if (a.live >= 0 && a.prefixCount > 0 && a.n > a.prefixCount) fold(a.live, contrast(a), x, y);
        startOctave(a, b.live);
        if (featuresOn_) startFeatureOctave(i);
        if (b.prefixCount > 0) a.prefixCount = 0;
      } else if (b.live < a.live || b.prefixCount > 0) {
        a.prefixCount = 0;
      }
      a.sum += b.sum;
      a.n += b.n;
      if (featuresOn_) {
        FeatureCell& fa = features_[i];
        const FeatureCell& fb = other.features_[i];
        for (int k = 0; k < kFeatureChannels; ++k) fa.sum[k] += fb.sum[k], fa.sumSq[k] += fb.sumSq[k];
      }
      if (converges) freeze(a);
    }
    if (variance_) sumSq_[i] += other.sumSq_[i];
  }
  if (other.adaptive_) {
    adaptive_ = true;
    checked_ = std::max(checked_, other.checked_);
    const std::uint64_t old = frozen_.lo;
    frozen_.lo += other.frozen_.lo;
    frozen_.hi += other.frozen_.hi + (frozen_.lo < old ? 1 : 0);
    frozen_.terms += other.frozen_.terms;
  }
  if (other.folds_) {
    if (!folds_) folds_ = std::make_unique<Folds>();
    for (int s = 0; s < kStripes; ++s)
      for (int j = 0; j < kMaxOctaves; ++j) {
        const Fold& b = other.folds_->f[s][j];
        Fold& a = folds_->f[s][j];
        const std::uint64_t lo = b.lo.load(std::memory_order_relaxed), old = a.lo.load(std::memory_order_relaxed);
        a.lo.store(old + lo, std::memory_order_relaxed);
        a.hi.store(a.hi.load(std::memory_order_relaxed) + b.hi.load(std::memory_order_relaxed) + (old + lo < old ? 1 : 0),
                   std::memory_order_relaxed);
        a.terms.store(a.terms.load(std::memory_order_relaxed) + b.terms.load(std::memory_order_relaxed),
                      std::memory_order_relaxed);
      }
  }
}

Image Film::resolve() const {
  Image out;
  resolveInto(out);
  return out;
}

void Film::resolveInto(Image& out) const {
  out.width = width_;
  out.height = height_;
  out.rgb.resize(3 * cells_.size());
  resolveRows(0, height_, out.rgb.data());
}

void Film::resolveRows(int y0, int y1, float* rgb) const {
  const std::size_t end = std::size_t(y1) * std::size_t(width_);
  for (std::size_t i = std::size_t(y0) * std::size_t(width_), o = 0; i < end; ++i, o += 3) {
    const Cell& p = cells_[i];
    const double inv = p.n ? 1.0 / double(p.n) : 0.0;
    rgb[o + 0] = float(p.sum.x * inv);
    rgb[o + 1] = float(p.sum.y * inv);
    rgb[o + 2] = float(p.sum.z * inv);
  }
}

int Film::resolvePreviewInto(Image& out, std::size_t maxPixels) const {
  int k = 1;
  auto size = [&](int s) { return std::size_t((width_ + s - 1) / s) * std::size_t((height_ + s - 1) / s); };
  while (size(k) > std::max<std::size_t>(maxPixels, 1)) ++k;
  if (k == 1) {
    resolveInto(out);
    return 1;
  }
  out.width = (width_ + k - 1) / k;
  out.height = (height_ + k - 1) / k;
  out.rgb.assign(3 * out.pixelCount(), 0.f);
  for (int by = 0; by < out.height; ++by)
    for (int bx = 0; bx < out.width; ++bx) {
      double acc[3] = {0, 0, 0};
      int count = 0;
      for (int y = by * k; y < std::min(height_, (by + 1) * k); ++y)
        for (int x = bx * k; x < std::min(width_, (bx + 1) * k); ++x, ++count) {
          const Cell& p = cells_[index(x, y)];
          if (p.n == 0) continue;
          const double inv = 1.0 / double(p.n);
          for (int c = 0; c < 3; ++c) acc[c] += p.sum[c] * inv;
        }
      float* o = &out.rgb[3 * (std::size_t(by) * std::size_t(out.width) + std::size_t(bx))];
      for (int c = 0; c < 3; ++c) o[c] = float(acc[c] / double(count));
    }
  return k;
}

std::string Film::serialize() const {
  std::string out;
  serializeInto(out);
  return out;
}

namespace {
std::size_t pixelBytes(std::uint32_t n, std::int8_t live, std::uint32_t prefixCount, bool variance, bool adaptive,
                       bool features) {
  const std::size_t flags = adaptive ? 1 : 0;
  if (n == 0) return flags + 4;
  const bool prefix = live >= 0 && prefixCount > 0;
  return flags + 4 + kSumsBytes + 1 + (variance ? kSumsBytes : 0) + (live >= 0 ? 4 + (prefix ? 3 * sizeof(float) : 0) : 0) +
         (features ? kFeatureBytes + (prefix ? kFeaturePrefixBytes : 0) : 0);
}
}  // namespace

// The folded octaves as the header stores them (their totals are sums over stripes: computed once).
struct Film::SerialHeader {
  int folded = 0;
  u128 totals[kMaxOctaves] = {};
  std::uint64_t terms[kMaxOctaves] = {};
};

Film::SerialHeader Film::serialHeader() const {
  SerialHeader h;
  if (folds_)
    for (int j = 0; j < kMaxOctaves; ++j) {
      h.totals[j] = foldTotal(*folds_, kStripes, j, h.terms[j]);
      h.folded += h.terms[j] > 0;
    }
  return h;
}

std::size_t Film::serializedSize() const { return serializedSize(serialHeader()); }

std::size_t Film::serializedSize(const SerialHeader& h) const {
  std::size_t size = kHeaderBytes + std::size_t(h.folded) * kFoldBytes + (adaptive_ ? kAdaptiveHeaderBytes : 0);
  for (const Cell& p : cells_) size += pixelBytes(p.n, p.live, p.prefixCount, variance_, adaptive_, featuresOn_);
  return size;
}

char* Film::writeHeader(const SerialHeader& h, char* at) const {
  Writer w{at};
  std::memcpy(w.p, kMagic, sizeof(kMagic));
  w.p += sizeof(kMagic);
  w.put(kSerialVersion);
  w.put(std::int32_t(width_));
  w.put(std::int32_t(height_));
  w.put(std::uint8_t((variance_ ? kFlagVariance : 0) | (adaptive_ ? kFlagAdaptive : 0) |
                     (featuresOn_ ? kFlagFeatures : 0)));
  w.put(std::uint8_t(h.folded));
  for (int j = 0; j < kMaxOctaves; ++j) {
    if (!h.terms[j]) continue;
    w.put(std::uint8_t(j));
    w.put(std::uint64_t(h.totals[j]));
    w.put(std::uint64_t(h.totals[j] >> 64));
    w.put(h.terms[j]);
  }
  if (adaptive_) {
    w.put(checked_);
    w.put(frozen_.lo);
    w.put(frozen_.hi);
    w.put(frozen_.terms);
  }
  return w.p;
}

char* Film::writePixel(std::size_t i, char* at) const {
  Writer w{at};
  const Cell& p = cells_[i];
  if (adaptive_) w.put(p.flags);
  w.put(p.n);
  if (p.n == 0) return w.p;
  for (int c = 0; c < 3; ++c) w.put(p.sum[c]);
  w.put(p.live);
  if (p.live >= 0) {
    w.put(p.prefixCount);
    if (p.prefixCount > 0)
      for (int c = 0; c < 3; ++c) w.put(p.prefix[c]);
  }
  if (variance_)
    for (int c = 0; c < 3; ++c) w.put(sumSq_[i][c]);
  if (featuresOn_) {
    const FeatureCell& f = features_[i];
    for (float v : f.sum) w.put(v);
    for (float v : f.sumSq) w.put(v);
    if (p.live >= 0 && p.prefixCount > 0)
      for (float v : f.prefix) w.put(v);
  }
  return w.p;
}

void Film::serializeInto(std::string& out) const {
  // Exact size first: one allocation, no growth.
  const SerialHeader h = serialHeader();
  out.resize(serializedSize(h));
  char* at = writeHeader(h, out.data());
  for (std::size_t i = 0; i < cells_.size(); ++i) at = writePixel(i, at);
}

void Film::serializeTo(const std::function<void(std::string_view)>& sink, std::string& buffer,
                       std::size_t chunkBytes) const {
  const std::size_t most = kHeaderBytes + kMaxOctaves * kFoldBytes + kAdaptiveHeaderBytes;  // a header at its largest
  // A pixel at its largest for this film (feature layers and the flag byte only when it keeps them).
  const std::size_t pixelMax =
      kPixelMaxBytes - (featuresOn_ ? 0 : kFeatureBytes + kFeaturePrefixBytes) - (adaptive_ ? 0 : 1);
  const std::size_t cap = std::max(std::min(chunkBytes, most + cells_.size() * pixelMax), most + pixelMax);
  if (buffer.size() < cap) buffer.resize(cap);
  char* const begin = buffer.data();
  char* at = writeHeader(serialHeader(), begin);
  for (std::size_t i = 0; i < cells_.size(); ++i) {
    if (std::size_t(at - begin) + pixelMax > cap) {
      sink(std::string_view(begin, std::size_t(at - begin)));
      at = begin;
    }
    at = writePixel(i, at);
  }
  if (at != begin) sink(std::string_view(begin, std::size_t(at - begin)));
}

Film Film::deserialize(std::string_view bytes) {
  if (bytes.size() < sizeof(kMagic) + 4 || std::memcmp(bytes.data(), kMagic, sizeof(kMagic)) != 0)
    throw Error("film data: bad magic or truncated header");
  std::size_t at = sizeof(kMagic);
  const auto version = get<std::uint32_t>(bytes, at);
  if (version == 1 || version == 2)
    throw Error("film data: version " + std::to_string(version) +
                " (the 152-byte film before compact octave state) is no longer supported: its error estimate "
                "cannot be continued; render the job again");
  if (version != kSerialVersion) throw Error("film data: unsupported version " + std::to_string(version));
  if (bytes.size() < kHeaderBytes) throw Error("film data: truncated header");
  const auto w = get<std::int32_t>(bytes, at);
  const auto h = get<std::int32_t>(bytes, at);
  checkSize(w, h);
  const auto flags = get<std::uint8_t>(bytes, at);
  if (flags > (kFlagVariance | kFlagAdaptive | kFlagFeatures))
    throw Error("film data: unknown flags " + std::to_string(int(flags)));
  const bool adaptive = flags & kFlagAdaptive;
  const auto folded = get<std::uint8_t>(bytes, at);
  if (folded > kMaxOctaves) throw Error("film data: " + std::to_string(int(folded)) + " folded octaves");
  const std::size_t count = std::size_t(w) * std::size_t(h);
  const std::size_t header = kHeaderBytes + folded * kFoldBytes + (adaptive ? kAdaptiveHeaderBytes : 0);
  const std::size_t left = bytes.size() - std::min(bytes.size(), header);
  if (left < count * kPixelMinBytes || left > count * kPixelMaxBytes)
    throw Error("film data: " + std::to_string(bytes.size()) + " bytes cannot hold " + std::to_string(w) + "x" +
                std::to_string(h) + " pixels");
  Film film(w, h, flags & kFlagVariance ? Variance::Keep : Variance::Off);
  if (flags & kFlagFeatures) film.keepFeatures();
  int previous = -1;
  for (int k = 0; k < folded; ++k) {
    const int j = get<std::uint8_t>(bytes, at);
    const auto lo = get<std::uint64_t>(bytes, at), hi = get<std::uint64_t>(bytes, at), terms = get<std::uint64_t>(bytes, at);
    if (j <= previous || j >= kMaxOctaves || terms == 0 || terms % 3 != 0 || terms / 3 > count ||
        hi > std::uint64_t(kMaxContrast) * (terms / 3))
      throw Error("film data: inconsistent folded octave " + std::to_string(j));
    previous = j;
    Fold& f = film.folds_->f[0][j];
    f.lo.store(lo, std::memory_order_relaxed);
    f.hi.store(hi, std::memory_order_relaxed);
    f.terms.store(terms, std::memory_order_relaxed);
  }
  if (adaptive) {
    film.adaptive_ = true;
    film.checked_ = get<std::uint64_t>(bytes, at);
    film.frozen_.lo = get<std::uint64_t>(bytes, at);
    film.frozen_.hi = get<std::uint64_t>(bytes, at);
    film.frozen_.terms = get<std::uint64_t>(bytes, at);
    if (film.frozen_.terms % 3 != 0 || film.frozen_.terms / 3 > count ||
        film.frozen_.hi > std::uint64_t(kMaxContrast) * (film.frozen_.terms / 3))
      throw Error("film data: inconsistent frozen sums");
  }
  std::uint64_t converged = 0;
  for (std::size_t i = 0; i < count; ++i) {
    Cell& p = film.cells_[i];
    if (adaptive) {
      p.flags = get<std::uint8_t>(bytes, at);
      if (p.flags & ~kConverged) throw Error("film data: unknown pixel flags " + std::to_string(int(p.flags)));
      converged += p.flags & kConverged;
    }
    p.n = get<std::uint32_t>(bytes, at);
    if (p.n == 0) continue;
    for (int c = 0; c < 3; ++c) p.sum[c] = get<double>(bytes, at);
    for (int c = 0; c < 3; ++c)
      if (!std::isfinite(p.sum[c])) throw Error("film data: non-finite sums");
    p.live = get<std::int8_t>(bytes, at);
    if (p.live < -1 || p.live >= kMaxOctaves) throw Error("film data: bad live octave " + std::to_string(int(p.live)));
    if (p.live >= 0) {
      p.prefixCount = get<std::uint32_t>(bytes, at);
      // The live octave [2^j, 2^(j+1)) holds between 1 and 2^j of the pixel's samples.
      const std::uint64_t inOctave = p.prefixCount < p.n ? p.n - p.prefixCount : 0;
      if (inOctave == 0 || (p.live < 32 && inOctave > (std::uint64_t(1) << p.live)))
        throw Error("film data: inconsistent octave " + std::to_string(int(p.live)) + " with " +
                    std::to_string(inOctave) + " of " + std::to_string(p.n) + " samples");
      if (p.prefixCount > 0)
        for (float& v : p.prefix) {
          v = get<float>(bytes, at);
          if (!std::isfinite(v)) throw Error("film data: non-finite prefix mean");
        }
    }
    if (film.variance_)
      for (int c = 0; c < 3; ++c) {
        const double v = get<double>(bytes, at);
        if (!std::isfinite(v) || v < 0.0) throw Error("film data: non-finite or negative sums of squares");
        film.sumSq_[i][c] = v;
      }
    if (film.featuresOn_) {
      FeatureCell& f = film.features_[i];
      auto readAll = [&](float* out, bool nonNegative) {
        for (int k = 0; k < kFeatureChannels; ++k) {
          out[k] = get<float>(bytes, at);
          if (!std::isfinite(out[k]) || (nonNegative && out[k] < 0.f))
            throw Error("film data: non-finite or negative feature sums");
        }
      };
      readAll(f.sum, false);
      readAll(f.sumSq, true);
      if (p.live >= 0 && p.prefixCount > 0) readAll(f.prefix, false);
    }
  }
  if (at != bytes.size())
    throw Error("film data: " + std::to_string(bytes.size() - at) + " bytes after the last pixel");
  if (film.frozen_.terms / 3 > converged) throw Error("film data: frozen terms of more pixels than converged");
  return film;
}

}  // namespace lucent
