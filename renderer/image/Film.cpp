#include "renderer/image/Film.h"

#include <bit>
#include <cmath>
#include <cstring>

#include "renderer/core/Error.h"
#include "renderer/core/Limits.h"

namespace lucent {

namespace {

static_assert(std::endian::native == std::endian::little, "Film serialization assumes little-endian");
constexpr char kMagic[8] = {'L', 'U', 'C', 'F', 'I', 'L', 'M', '\0'};
constexpr std::size_t kHeaderBytes = sizeof(kMagic) + 4 + 4 + 4;
constexpr std::size_t kPixelBytes = 6 * sizeof(double) + sizeof(std::uint64_t);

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

double Film::errorEstimate() const {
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

void Film::clear() { std::fill(pixels_.begin(), pixels_.end(), Pixel{}); }

void Film::merge(const Film& other) {
  if (other.width_ != width_ || other.height_ != height_)
    throw Error("film merge: size " + std::to_string(other.width_) + "x" + std::to_string(other.height_) +
                " does not match " + std::to_string(width_) + "x" + std::to_string(height_));
  for (std::size_t i = 0; i < pixels_.size(); ++i) {
    pixels_[i].sum += other.pixels_[i].sum;
    pixels_[i].sumSq += other.pixels_[i].sumSq;
    pixels_[i].n += other.pixels_[i].n;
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
  out.reserve(kHeaderBytes + pixels_.size() * kPixelBytes);
  out.append(kMagic, sizeof(kMagic));
  put(out, kSerialVersion);
  put(out, std::int32_t(width_));
  put(out, std::int32_t(height_));
  for (const Pixel& p : pixels_) {
    for (int c = 0; c < 3; ++c) put(out, p.sum[c]);
    for (int c = 0; c < 3; ++c) put(out, p.sumSq[c]);
    put(out, p.n);
  }
  return out;
}

Film Film::deserialize(std::string_view bytes) {
  if (bytes.size() < kHeaderBytes || std::memcmp(bytes.data(), kMagic, sizeof(kMagic)) != 0)
    throw Error("film data: bad magic or truncated header");
  std::size_t at = sizeof(kMagic);
  const auto version = get<std::uint32_t>(bytes, at);
  if (version != kSerialVersion) throw Error("film data: unsupported version " + std::to_string(version));
  const auto w = get<std::int32_t>(bytes, at);
  const auto h = get<std::int32_t>(bytes, at);
  checkSize(w, h);
  const std::size_t count = std::size_t(w) * std::size_t(h);
  if (bytes.size() != kHeaderBytes + count * kPixelBytes)
    throw Error("film data: " + std::to_string(bytes.size()) + " bytes, expected " +
                std::to_string(kHeaderBytes + count * kPixelBytes));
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
  }
  return film;
}

}  // namespace lucent
