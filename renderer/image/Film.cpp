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
constexpr std::size_t kHeaderBytes = sizeof(kMagic) + 4 + 4 + 4;
// Per pixel: the totals, then a slot mask and the used octave slots only (see Film.h).
constexpr std::size_t kTotalsBytes = 6 * sizeof(double) + sizeof(std::uint64_t);
constexpr std::size_t kOctaveBytes = 3 * sizeof(double) + sizeof(std::uint32_t);
constexpr std::size_t kPixelMaxBytes = kTotalsBytes + 1 + Film::kOctaves * (1 + kOctaveBytes);

void checkSize(int width, int height) {
  if (width < 0 || height < 0 || width > limits::kMaxFilmDimension || height > limits::kMaxFilmDimension ||
      std::int64_t(width) * height > limits::kMaxPixels)
    throw Error("film size " + std::to_string(width) + "x" + std::to_string(height) + " out of range");
}

template <typename T>
void put(std::string& out, const T& v) {
  char buf[sizeof(T)];
  std::memcpy(buf, &v, sizeof(T));
  out.append(buf, sizeof(T));
}

template <typename T>
T get(std::string_view bytes, std::size_t& at) {
  if (bytes.size() - at < sizeof(T)) throw Error("film data: truncated");
  T v;
  std::memcpy(&v, bytes.data() + at, sizeof(T));
  at += sizeof(T);
  return v;
}

}  // namespace

Film::Film(int width, int height) : width_(width), height_(height) {
  checkSize(width, height);
  pixels_.resize(std::size_t(width) * std::size_t(height));
}

Color Film::mean(int x, int y) const {
  const Pixel& p = pixel(x, y);
  if (p.n == 0) return Color(0.f);
  return Color(p.sum / double(p.n));
}

std::uint64_t Film::totalSamples() const {
  std::uint64_t n = 0;
  for (const Pixel& p : pixels_) n += p.n;
  return n;
}

double Film::iidErrorEstimate() const {
  // Per pixel and channel: the sample variance s^2 = (sumSq - sum^2/n) / (n - 1), the variance of the
  // mean s^2 / n, relative to mean^2 + 0.01 (the 0.01 keeps black pixels from dominating). Pixels with
  // fewer than two samples have no variance estimate and are left out; with none left the error is
  // unknown and reported as infinity.
  double acc = 0.0;
  std::size_t terms = 0;
  for (const Pixel& p : pixels_) {
    if (p.n < 2) continue;
    const double n = double(p.n);
    for (int c = 0; c < 3; ++c) {
      const double m = p.sum[c] / n;
      const double s2 = std::max(0.0, (p.sumSq[c] - p.sum[c] * m) / (n - 1.0));
      acc += (s2 / n) / (m * m + 0.01);
    }
    terms += 3;
  }
  if (terms == 0) return std::numeric_limits<double>::infinity();
  return std::sqrt(acc / double(terms));
}

namespace {

// Accumulates, over pixels and channels, (a - b)^2 n1 n2 / (n1 + n2)^2 / (mean^2 + 0.01) for two
// disjoint parts of a pixel's samples with sums a, b and counts n1, n2. For parts whose means have the
// same distribution (the two aligned halves of a power-of-two block of Sobol indices, or any two sets of
// independent samples) E[(A - B)^2] / 4 = var(half mean) - var(whole mean): exactly var(mean) for
// independent samples, (2^rate - 1) var(mean) when var(mean) ~ n^-rate. The weight n1 n2 / (n1 + n2)^2
// is 1/4 for equal halves and keeps the independent case exact when a dropped (NaN) sample makes them
// unequal.
struct SplitSum {
  double acc = 0.0;
  std::size_t terms = 0;
  void add(const DVec3& a, double n1, const DVec3& b, double n2, const DVec3& mean) {
    const double w = n1 * n2 / ((n1 + n2) * (n1 + n2));
    for (int c = 0; c < 3; ++c) {
      const double d = a[c] / n1 - b[c] / n2;
      acc += d * d * w / (mean[c] * mean[c] + 0.01);
    }
    terms += 3;
  }
  double mean() const { return acc / double(terms); }
};

}  // namespace

Film::Model Film::model() const {
  // The newest octave present anywhere, and how many of its samples the fullest pixel holds.
  int top = -1;
  for (const Pixel& p : pixels_)
    for (const Octave& o : p.octave) top = std::max(top, o.index);
  if (top < 0) return {-1.0, 1.0};  // no indexed sample beyond index 0: see errorEstimate()
  std::uint64_t topCount = 0;
  for (const Pixel& p : pixels_) {
    const Octave& o = p.octave[top % kOctaves];
    if (o.index == top) topCount = std::max<std::uint64_t>(topCount, o.n);
  }
  // The last complete power-of-two block [0, N) is the net the estimate is about; a partial newest
  // octave [N, N + r) is the start of the next block, modelled below.
  const bool complete = top >= 63 || topCount >= (std::uint64_t(1) << top);
  const int split = complete ? top : top - 1;  // [0, N) = [0, 2^split) + octave `split`
  const int partial = complete ? -1 : top;
  if (split < 0) return {-1.0, 1.0};           // only index 0 and part of octave 0: cannot happen
  auto octave = [](const Pixel& p, int j) -> const Octave* {
    if (j < 0) return nullptr;
    const Octave& o = p.octave[j % kOctaves];
    return o.index == j ? &o : nullptr;
  };
  // Level k splits [0, N / 2^k) into [0, N / 2^(k+1)) and octave split - k: the Haar contrasts of the
  // first block at each scale, uncorrelated with each other for independent samples.
  constexpr int kLevels = 3;
  const int levels = std::min(kLevels, split + 1);  // level k needs octave split - k >= 0
  SplitSum d[kLevels];
  for (const Pixel& p : pixels_) {
    if (p.n == 0) continue;
    const DVec3 mean = p.sum / double(p.n);
    DVec3 first = p.sum;
    double firstN = double(p.n);
    if (const Octave* r = octave(p, partial)) first -= r->sum, firstN -= double(r->n);
    for (int k = 0; k < levels; ++k) {
      // A pixel without the octave (every sample of it dropped as NaN, or a tile of a pass cut short,
      // which render() never estimates) stays out of that level.
      const Octave* second = octave(p, split - k);
      if (!second) break;
      first -= second->sum;
      firstN -= double(second->n);
      if (!(firstN > 0)) break;
      d[k].add(first, firstN, second->sum, double(second->n), mean);
    }
  }
  if (d[0].terms == 0) return {-1.0, 1.0};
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
  double D[kLevels];
  int used = 0;
  while (used < levels && d[used].terms > 0) D[used] = d[used].mean(), ++used;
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
  if (partial >= 0) {
    // [0, N) plus the first r samples of the next block, taken as independent of each other, the r
    // samples modelled as a net of their size, and the mean of all as their count-weighted average.
    // Conservative: the r samples are correlated with the N (the full block of 2N does better, and the
    // estimate drops when it completes).
    const double N = std::exp2(double(split + 1)), r = double(topCount);
    const double vR = u * (N / r) + w * std::pow(N / r, 3.0);
    variance = (N * N * variance + r * r * vR) / ((N + r) * (N + r));
  }
  return {variance, rate};
}

double Film::errorEstimate() const {
  const Model m = model();
  // Without indexed samples (only the index-less addSample, or only sample 0) the samples can only be
  // taken as independent: that also gives infinity for fewer than two samples per pixel.
  if (m.variance < 0) return iidErrorEstimate();
  return std::sqrt(m.variance);
}

double Film::errorRate() const { return model().rate; }

void Film::clear() { std::fill(pixels_.begin(), pixels_.end(), Pixel{}); }

void Film::merge(const Film& other) {
  if (other.width_ != width_ || other.height_ != height_)
    throw Error("film merge: size " + std::to_string(other.width_) + "x" + std::to_string(other.height_) +
                " does not match " + std::to_string(width_) + "x" + std::to_string(height_));
  for (std::size_t i = 0; i < pixels_.size(); ++i) {
    pixels_[i].sum += other.pixels_[i].sum;
    pixels_[i].sumSq += other.pixels_[i].sumSq;
    pixels_[i].n += other.pixels_[i].n;
    // Per slot, the newer octave wins (the older one was left behind by a later range) and the same
    // octave adds: the result is the film of the union of both sample sets.
    for (int k = 0; k < kOctaves; ++k) {
      Octave& a = pixels_[i].octave[k];
      const Octave& b = other.pixels_[i].octave[k];
      if (b.index == a.index) {
        a.sum += b.sum;
        a.n += b.n;
      } else if (b.index > a.index) {
        a = b;
      }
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
  out.rgb.resize(3 * pixels_.size());
  for (std::size_t i = 0; i < pixels_.size(); ++i) {
    const Pixel& p = pixels_[i];
    const double inv = p.n ? 1.0 / double(p.n) : 0.0;
    out.rgb[3 * i + 0] = float(p.sum.x * inv);
    out.rgb[3 * i + 1] = float(p.sum.y * inv);
    out.rgb[3 * i + 2] = float(p.sum.z * inv);
  }
}

std::string Film::serialize() const {
  std::string out;
  serializeInto(out);
  return out;
}

void Film::serializeInto(std::string& out) const {
  out.clear();
  out.reserve(kHeaderBytes + pixels_.size() * kPixelMaxBytes);
  out.append(kMagic, sizeof(kMagic));
  put(out, kSerialVersion);
  put(out, std::int32_t(width_));
  put(out, std::int32_t(height_));
  for (const Pixel& p : pixels_) {
    for (int c = 0; c < 3; ++c) put(out, p.sum[c]);
    for (int c = 0; c < 3; ++c) put(out, p.sumSq[c]);
    put(out, p.n);
    // Slot mask: bit k = slot k is used, bit 3 + k = its sums are the pixel's totals (every sample of
    // the pixel is in that octave: the common case of a range film), so only its index follows.
    std::uint8_t mask = 0;
    for (int k = 0; k < kOctaves; ++k) {
      const Octave& o = p.octave[k];
      if (o.index < 0) continue;
      mask |= std::uint8_t(1u << k);
      if (o.n == p.n && o.sum == p.sum) mask |= std::uint8_t(1u << (3 + k));
    }
    put(out, mask);
    for (int k = 0; k < kOctaves; ++k) {
      const Octave& o = p.octave[k];
      if (o.index < 0) continue;
      put(out, std::int8_t(o.index));
      if (mask & (1u << (3 + k))) continue;
      for (int c = 0; c < 3; ++c) put(out, o.sum[c]);
      put(out, o.n);
    }
  }
}

Film Film::deserialize(std::string_view bytes) {
  if (bytes.size() < kHeaderBytes || std::memcmp(bytes.data(), kMagic, sizeof(kMagic)) != 0)
    throw Error("film data: bad magic or truncated header");
  std::size_t at = sizeof(kMagic);
  const auto version = get<std::uint32_t>(bytes, at);
  if (version == 1)
    throw Error("film data: version 1 (before per-octave sums) is no longer supported: its error estimate "
                "cannot be continued; render the job again");
  if (version != kSerialVersion) throw Error("film data: unsupported version " + std::to_string(version));
  const auto w = get<std::int32_t>(bytes, at);
  const auto h = get<std::int32_t>(bytes, at);
  checkSize(w, h);
  const std::size_t count = std::size_t(w) * std::size_t(h);
  const std::size_t left = bytes.size() - kHeaderBytes;
  if (left < count * (kTotalsBytes + 1) || left > count * kPixelMaxBytes)
    throw Error("film data: " + std::to_string(bytes.size()) + " bytes cannot hold " + std::to_string(w) + "x" +
                std::to_string(h) + " pixels");
  Film film(w, h);
  for (Pixel& p : film.pixels_) {
    for (int c = 0; c < 3; ++c) p.sum[c] = get<double>(bytes, at);
    for (int c = 0; c < 3; ++c) p.sumSq[c] = get<double>(bytes, at);
    p.n = get<std::uint64_t>(bytes, at);
    for (int c = 0; c < 3; ++c)
      if (!std::isfinite(p.sum[c]) || !std::isfinite(p.sumSq[c]) || p.sumSq[c] < 0.0)
        throw Error("film data: non-finite or negative sums");
    if (p.n == 0 && (p.sum != DVec3(0.0) || p.sumSq != DVec3(0.0)))
      throw Error("film data: sums in a pixel without samples");
    const auto mask = get<std::uint8_t>(bytes, at);
    if (mask >> (2 * kOctaves) || ((mask >> kOctaves) & ~mask) != 0)
      throw Error("film data: bad octave slot mask " + std::to_string(int(mask)));
    std::uint64_t inOctaves = 0;
    for (int k = 0; k < kOctaves; ++k) {
      if (!(mask & (1u << k))) continue;
      Octave& o = p.octave[k];
      o.index = get<std::int8_t>(bytes, at);
      if (mask & (1u << (kOctaves + k))) {
        if (p.n > std::numeric_limits<std::uint32_t>::max()) throw Error("film data: octave count overflows");
        o.sum = p.sum, o.n = std::uint32_t(p.n);
      } else {
        for (int c = 0; c < 3; ++c) o.sum[c] = get<double>(bytes, at);
        o.n = get<std::uint32_t>(bytes, at);
      }
      for (int c = 0; c < 3; ++c)
        if (!std::isfinite(o.sum[c])) throw Error("film data: non-finite octave sums");
      // Octave j in slot j % kOctaves, holding between 1 and 2^j samples.
      if (o.index < 0 || o.index > 63 || o.index % kOctaves != k || o.n == 0 ||
          (o.index < 32 && o.n > (std::uint64_t(1) << o.index)))
        throw Error("film data: inconsistent octave " + std::to_string(o.index) + " with " + std::to_string(o.n) +
                    " samples in slot " + std::to_string(k));
      inOctaves += o.n;
    }
    if (inOctaves > p.n) throw Error("film data: octaves hold more samples than their pixel");
  }
  if (at != bytes.size())
    throw Error("film data: " + std::to_string(bytes.size() - at) + " bytes after the last pixel");
  return film;
}

}  // namespace lucent
