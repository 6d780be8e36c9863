#include "renderer/shading/Texture.h"

#include <algorithm>
#include <array>
#include <cmath>
#include <exception>
#include <optional>
#include <string>
#include <type_traits>

#include "renderer/core/Error.h"
#include "renderer/core/Half.h"
#include "renderer/core/Parallel.h"
#include "renderer/image/ImageIO.h"

namespace lucent {

namespace {

// Repeat wrapping of a texel index (handles negatives).
inline int wrapIndex(int i, int n) {
  const int r = i % n;
  return r < 0 ? r + n : r;
}

// uv in [0, 1) by repeat. Non-finite coordinates (a degenerate interpolation upstream) map to 0 rather
// than to an undefined float->int conversion.
inline float wrapUnit(float u) {
  if (!std::isfinite(u)) return 0.f;
  const float f = u - std::floor(u);
  return f < 1.f ? f : 0.f;  // u = -1e-9 gives f = 1 in float
}

// Catmull-Rom weights for the four taps around a sample at fraction t in [0, 1).
inline void catmullRom(float t, float w[4]) {
  const float t2 = t * t, t3 = t2 * t;
  w[0] = 0.5f * (-t3 + 2.f * t2 - t);
  w[1] = 0.5f * (3.f * t3 - 5.f * t2 + 2.f);
  w[2] = 0.5f * (-3.f * t3 + 4.f * t2 + t);
  w[3] = 0.5f * (t3 - t2);
}

// Integral over [0, x] of the unit square wave of period 2 that is 0 on [0,1) and 1 on [1,2).
inline double squareWaveIntegral(double x) {
  const double k = std::floor(x * 0.5);
  return k + std::max(0.0, x - 2.0 * k - 1.0);
}

// Mean of that square wave over [c - w/2, c + w/2] (w > 0). Very wide windows are exactly 1/2 on average
// (and would lose all precision in the difference below).
inline double squareWaveAverage(double c, double w) {
  if (!(w < 1e6)) return 0.5;
  return (squareWaveIntegral(c + 0.5 * w) - squareWaveIntegral(c - 0.5 * w)) / w;
}

}  // namespace

// ---------------------------------------------------------------------------------------------------
// MipMap

namespace {

// One level of a chain as typed texels: T the element (uint8_t codes, uint16_t halves, float), C the
// channels (1 or 3).
template <class T, int C>
struct LevelView {
  static constexpr int kChannels = C;
  const T* data;
  int width, height;
  const float* table;  // T = uint8_t: code -> linear
  float decode(T v) const {
    if constexpr (std::is_same_v<T, std::uint8_t>) return table[v];
    else if constexpr (std::is_same_v<T, std::uint16_t>) return halfToFloat(v);
    else return v;
  }
  Color at(int x, int y) const {
    const T* p = data + (std::size_t(y) * std::size_t(width) + std::size_t(x)) * C;
    if constexpr (C == 1) return Color(decode(p[0]));
    else return Color(decode(p[0]), decode(p[1]), decode(p[2]));
  }
  Color wrapped(int x, int y) const { return at(wrapIndex(x, width), wrapIndex(y, height)); }
};

template <class T, int C>
struct ChainView {
  const std::vector<MipMap::Level>* levels;
  const float* table;
  LevelView<T, C> level(int l) const {
    const MipMap::Level& L = (*levels)[std::size_t(l)];
    return {static_cast<const T*>(L.data), L.width, L.height, table};
  }
};

template <class V>
Color nearestIn(const V& L, Vec2 uv) {
  const int x = std::min(L.width - 1, int(wrapUnit(uv.x) * L.width));
  const int y = std::min(L.height - 1, int(wrapUnit(uv.y) * L.height));
  return L.at(x, y);
}

template <class V>
Color bilinearIn(const V& L, Vec2 uv) {
  const float x = wrapUnit(uv.x) * L.width - 0.5f, y = wrapUnit(uv.y) * L.height - 0.5f;
  const float x0f = std::floor(x), y0f = std::floor(y);
  const float fx = x - x0f, fy = y - y0f;
  const int x0 = int(x0f), y0 = int(y0f);
  return (1.f - fy) * ((1.f - fx) * L.wrapped(x0, y0) + fx * L.wrapped(x0 + 1, y0)) +
         fy * ((1.f - fx) * L.wrapped(x0, y0 + 1) + fx * L.wrapped(x0 + 1, y0 + 1));
}

template <class V>
Color bicubicIn(const V& L, Vec2 uv) {
  const float x = wrapUnit(uv.x) * L.width - 0.5f, y = wrapUnit(uv.y) * L.height - 0.5f;
  const float x0f = std::floor(x), y0f = std::floor(y);
  float wx[4], wy[4];
  catmullRom(x - x0f, wx);
  catmullRom(y - y0f, wy);
  const int x0 = int(x0f) - 1, y0 = int(y0f) - 1;
  Color c(0.f);
  for (int j = 0; j < 4; ++j) {
    Color row(0.f);
    for (int i = 0; i < 4; ++i) row += wx[i] * L.wrapped(x0 + i, y0 + j);
    c += wy[j] * row;
  }
  return c;
}

// Box weights of input texels [first, last] for output texel o of a reduction nIn -> nOut.
void boxWeights(int nIn, int nOut, int o, int& first, int& last, float* wts) {
  const double s = double(nIn) / nOut, a = o * s, b = (o + 1) * s;
  first = int(std::floor(a));
  last = std::min(nIn - 1, int(std::ceil(b)) - 1);
  for (int i = first; i <= last; ++i) wts[i - first] = float((std::min(b, i + 1.0) - std::max(a, double(i))) / s);
}

// The linear values half-way between consecutive sRGB codes: the nearest code of a linear value is
// the count of these at or below it (a binary search instead of a pow per mip texel).
const std::array<float, 255>& srgbCodeBounds() {
  static const std::array<float, 255> bounds = [] {
    std::array<float, 255> b{};
    for (int c = 0; c < 255; ++c) b[std::size_t(c)] = srgbToLinear((float(c) + 0.5f) / 255.f);
    return b;
  }();
  return bounds;
}

// Encodes a linear value back into the chain's element type.
struct Encoder {
  bool srgb = false;
  void put(float v, std::uint8_t& out) const {
    // NaN cannot occur (finite inputs, positive weights); clamp as a PNG writer does.
    const float c = std::clamp(v, 0.f, 1.f);
    if (srgb) {
      const auto& b = srgbCodeBounds();
      out = std::uint8_t(std::upper_bound(b.begin(), b.end(), c) - b.begin());
    } else {
      out = std::uint8_t(c * 255.f + 0.5f);
    }
  }
  void put(float v, std::uint16_t& out) const { out = floatToHalf(v); }
  void put(float v, float& out) const { out = v; }
};

// One reduction of a level: each output texel is the box average of the input area it covers, with
// fractional weights at the edges when the size is odd (w' = floor(w / 2)), so the mean is kept exactly
// (in float). Output rows are independent: split across threads. The arithmetic is the float order
// of the original two-pass reduction, so a float chain is bit for bit what it was. `exact` (not null):
// the level's unrounded values too, which the next level is reduced from, so that every level of a
// byte or half chain is within one rounding of the float chain's.
template <class In, class T, int C>
void reduceLevel(const In& in, T* out, float* exact, int w, int h, const Encoder& enc, int threads) {
  std::vector<int> fx(std::size_t(w) * 2);
  std::vector<float> wx(std::size_t(w) * 8);
  for (int x = 0; x < w; ++x) boxWeights(in.width, w, x, fx[2 * std::size_t(x)], fx[2 * std::size_t(x) + 1], &wx[8 * std::size_t(x)]);
  constexpr int kRows = 16;
  const int blocks = (h + kRows - 1) / kRows;
  parallelFor(blocks, blocks > 1 ? threads : 1, [&](int b) {
    std::vector<float> acc(std::size_t(w) * C);
    for (int y = b * kRows; y < std::min(h, (b + 1) * kRows); ++y) {
      int f, l;
      float wy[8];
      boxWeights(in.height, h, y, f, l, wy);
      std::fill(acc.begin(), acc.end(), 0.f);
      for (int j = f; j <= l; ++j) {
        for (int x = 0; x < w; ++x) {
          const int x0 = fx[2 * std::size_t(x)], x1 = fx[2 * std::size_t(x) + 1];
          float c[C] = {};
          for (int i = x0; i <= x1; ++i) {
            const float wt = wx[8 * std::size_t(x) + std::size_t(i - x0)];
            const auto* p = in.data + (std::size_t(j) * std::size_t(in.width) + std::size_t(i)) * C;
            for (int k = 0; k < C; ++k) c[k] += wt * in.decode(p[k]);
          }
          for (int k = 0; k < C; ++k) acc[std::size_t(x) * C + std::size_t(k)] += wy[j - f] * c[k];
        }
      }
      const std::size_t row = std::size_t(y) * std::size_t(w) * C;
      for (std::size_t k = 0; k < acc.size(); ++k) enc.put(acc[k], out[row + k]);
      if (exact) std::copy(acc.begin(), acc.end(), exact + row);
    }
  });
}

int elementBytes(MipMap::Format f) {
  return f == MipMap::Format::Byte ? 1 : f == MipMap::Format::Half ? 2 : 4;
}

}  // namespace

template <class F>
decltype(auto) MipMap::visit(F&& f) const {
  switch (format_) {
    case Format::Byte:
      if (channels_ == 1) return f(ChainView<std::uint8_t, 1>{&levels_, table_});
      return f(ChainView<std::uint8_t, 3>{&levels_, table_});
    case Format::Half:
      if (channels_ == 1) return f(ChainView<std::uint16_t, 1>{&levels_, table_});
      return f(ChainView<std::uint16_t, 3>{&levels_, table_});
    case Format::Float: break;
  }
  if (channels_ == 1) return f(ChainView<float, 1>{&levels_, table_});
  return f(ChainView<float, 3>{&levels_, table_});
}

MipMap::MipMap(Image level0) {
  if (level0.width <= 0 || level0.height <= 0 || level0.rgb.size() != 3 * level0.pixelCount())
    throw Error("texture: empty or malformed image");
  for (float v : level0.rgb)
    if (!std::isfinite(v)) throw Error("texture: image contains non-finite texels");
  format_ = Format::Float;
  channels_ = 3;
  levels_.push_back({level0.width, level0.height, nullptr});
  floats0_ = std::move(level0.rgb);
  levels_[0].data = floats0_.data();
  buildMips(1);  // small images (tests, derived maps): no arena
}

MipMap::MipMap(TexelImage level0, int threads) {
  const std::size_t n = std::size_t(level0.width) * std::size_t(level0.height) * std::size_t(level0.channels);
  if (level0.width <= 0 || level0.height <= 0 || (level0.channels != 1 && level0.channels != 3) ||
      (level0.bytes ? level0.u8.size() : level0.f16.size()) != n)
    throw Error("texture: empty or malformed image");
  channels_ = level0.channels;
  levels_.push_back({level0.width, level0.height, nullptr});
  if (level0.bytes) {
    format_ = Format::Byte;
    srgb_ = level0.srgb;
    table_ = srgb_ ? srgbByteTable() : byteTable();
    bytes0_ = std::move(level0.u8);
    levels_[0].data = bytes0_.data();
  } else {
    format_ = Format::Half;
    halves0_ = std::move(level0.f16);
    levels_[0].data = halves0_.data();
  }
  buildMips(threads);
}

std::size_t MipMap::storageBytes(int width, int height, int channels, Format format) {
  std::size_t n = 0;
  for (int w = width, h = height;; w = std::max(1, w / 2), h = std::max(1, h / 2)) {
    n += std::size_t(w) * std::size_t(h);
    if (w == 1 && h == 1) break;
  }
  return n * std::size_t(channels) * std::size_t(elementBytes(format));
}

std::size_t MipMap::bytes() const {
  return storageBytes(levels_[0].width, levels_[0].height, channels_, format_);
}

void MipMap::buildMips(int threads) {
  // Every level's size first: the mips live in one allocation (a third of level 0 at most).
  std::vector<std::pair<int, int>> sizes;
  std::size_t total = 0;
  for (int w = levels_[0].width, h = levels_[0].height; w > 1 || h > 1;) {
    w = std::max(1, w / 2), h = std::max(1, h / 2);
    sizes.push_back({w, h});
    total += std::size_t(w) * std::size_t(h) * std::size_t(channels_);
  }
  Encoder enc{srgb_};
  visit([&](auto chain) {
    using View = decltype(chain.level(0));
    using T = std::remove_const_t<std::remove_pointer_t<decltype(View::data)>>;
    constexpr int C = View::kChannels;
    std::vector<T>* store = nullptr;
    if constexpr (std::is_same_v<T, std::uint8_t>) store = &bytesMips_;
    else if constexpr (std::is_same_v<T, std::uint16_t>) store = &halvesMips_;
    else store = &floatsMips_;
    store->resize(total);
    // Rounded chains (bytes, halves) reduce each level from the previous one's unrounded values (two
    // buffers, the larger a quarter of level 0), a float chain from its own levels.
    constexpr bool rounded = !std::is_same_v<T, float>;
    std::vector<float> prev, next;
    std::size_t offset = 0;
    for (std::size_t k = 0; k < sizes.size(); ++k) {
      const auto [w, h] = sizes[k];
      T* out = store->data() + offset;
      if constexpr (rounded) next.resize(std::size_t(w) * std::size_t(h) * C);
      float* exact = rounded ? next.data() : nullptr;
      if (k == 0 || !rounded) {
        reduceLevel<View, T, C>(chain.level(int(levels_.size()) - 1), out, exact, w, h, enc, threads);
      } else {
        const MipMap::Level& up = levels_.back();
        const LevelView<float, C> in{prev.data(), up.width, up.height, nullptr};
        reduceLevel<LevelView<float, C>, T, C>(in, out, exact, w, h, enc, threads);
      }
      if constexpr (rounded) std::swap(prev, next);
      levels_.push_back({w, h, out});
      offset += std::size_t(w) * std::size_t(h) * std::size_t(channels_);
    }
  });
}

Image MipMap::decodeLevel(int level) const {
  level = clampLevel(level);
  Image img = Image::make(levels_[level].width, levels_[level].height);
  visit([&](auto chain) {
    const auto L = chain.level(level);
    for (int y = 0; y < L.height; ++y)
      for (int x = 0; x < L.width; ++x) img.set(x, y, L.at(x, y));
  });
  return img;
}

Color MipMap::texel(int level, int x, int y) const {
  level = clampLevel(level);
  return visit([&](auto chain) { return chain.level(level).wrapped(x, y); });
}

Color MipMap::nearest(Vec2 uv, int level) const {
  level = clampLevel(level);
  return visit([&](auto chain) { return nearestIn(chain.level(level), uv); });
}

Color MipMap::bilinear(Vec2 uv, int level) const {
  level = clampLevel(level);
  return visit([&](auto chain) { return bilinearIn(chain.level(level), uv); });
}

Color MipMap::bicubic(Vec2 uv, int level) const {
  level = clampLevel(level);
  return visit([&](auto chain) { return bicubicIn(chain.level(level), uv); });
}

float MipMap::mipLevel(const UvDerivatives& d) const {
  // In double, so that 1e30 derivatives do not overflow to Inf before the log.
  const double w = levels_[0].width, h = levels_[0].height;
  const double lx = std::hypot(double(d.dUVdx.x) * w, double(d.dUVdx.y) * h);
  const double ly = std::hypot(double(d.dUVdy.x) * w, double(d.dUVdy.y) * h);
  const double l = std::max(lx, ly);  // std::max drops a NaN in the second slot only: test both
  if (!(lx > 0.0) && !(ly > 0.0)) return 0.f;  // zero or NaN footprint: finest level
  const double L = std::isnan(l) ? (std::isnan(lx) ? ly : lx) : l;
  const double D = std::log2(L);  // Inf -> Inf, clamped below
  return float(std::clamp(D, 0.0, double(levels() - 1)));
}

Color MipMap::trilinear(Vec2 uv, const UvDerivatives& d) const {
  const float D = mipLevel(d);
  const int l0 = int(std::floor(D));
  const float t = D - float(l0);
  return visit([&](auto chain) {
    const Color c0 = bilinearIn(chain.level(l0), uv);
    if (t <= 0.f || l0 + 1 >= levels()) return c0;
    return (1.f - t) * c0 + t * bilinearIn(chain.level(l0 + 1), uv);
  });
}

Color MipMap::average() const { return texel(levels() - 1, 0, 0); }

// ---------------------------------------------------------------------------------------------------
// Textures

CheckerTexture::CheckerTexture(float scale, Color a, Color b, TextureFilter filter)
    : Texture(filter), scale_(scale), a_(a), b_(b) {}

Color CheckerTexture::evaluate(Vec2 uv, const UvDerivatives& d, TextureFilter filter) const {
  const double u = double(std::isfinite(uv.x) ? uv.x : 0.f) * scale_;
  const double v = double(std::isfinite(uv.y) ? uv.y : 0.f) * scale_;
  // Footprint: the box covering both derivative vectors, in checker cells. One pixel spans one
  // derivative (not pbrt's +-d, which blurs over two pixels), so the result is the pixel's box-filtered
  // mean, the quantity a pixel of the image is defined as (CONTRACT §2).
  auto width = [&](float a, float b) {
    const double w = std::max(std::abs(double(a)), std::abs(double(b))) * scale_;
    return std::isnan(w) ? 0.0 : w;
  };
  const double du = width(d.dUVdx.x, d.dUVdy.x), dv = width(d.dUVdx.y, d.dUVdy.y);
  double su, sv;  // fraction of "odd" along each axis
  if (filter == TextureFilter::Nearest || (du <= 0.0 && dv <= 0.0)) {
    su = std::fmod(std::floor(u), 2.0) != 0.0 ? 1.0 : 0.0;
    sv = std::fmod(std::floor(v), 2.0) != 0.0 ? 1.0 : 0.0;
  } else {
    // The checker is s(u) xor s(v) of two square waves; a box filter is separable over each wave, and
    // E[x xor y] = E[x] + E[y] - 2 E[x] E[y] for independent axes.
    su = du > 0.0 ? squareWaveAverage(u, du) : (std::fmod(std::floor(u), 2.0) != 0.0 ? 1.0 : 0.0);
    sv = dv > 0.0 ? squareWaveAverage(v, dv) : (std::fmod(std::floor(v), 2.0) != 0.0 ? 1.0 : 0.0);
  }
  const float odd = float(su + sv - 2.0 * su * sv);
  return a_ + (b_ - a_) * odd;
}

ImageTexture::ImageTexture(std::shared_ptr<const MipMap> mip, TextureFilter filter)
    : Texture(filter), mip_(std::move(mip)) {
  LUCENT_CHECK(mip_ != nullptr, "image texture without a mip map");
}

ImageTexture::ImageTexture(std::shared_ptr<const MipMap> mip, const ColorDesc& desc) : ImageTexture(std::move(mip), desc.filter) {
  factor_ = desc.factor;
  transform_ = desc.uv_transform;
  transformed_ = desc.uv_transform != glm::mat3(1.f);
  wrapU_ = desc.wrap_u;
  wrapV_ = desc.wrap_v;
}

namespace {
// Clamp-to-edge and mirrored repeat folded into [0, 1) before the (repeating) mip lookup. Clamping stops
// at the outermost texel centres of level 0, so bilinear never blends in the opposite edge there.
float wrapCoord(float u, TextureWrap wrap, int size) {
  if (!std::isfinite(u)) return 0.f;
  switch (wrap) {
    case TextureWrap::Repeat: return u;
    case TextureWrap::Clamp: {
      const float h = 0.5f / float(size);
      return std::clamp(u, h, 1.f - h);
    }
    case TextureWrap::Mirror: {
      const float t = u - 2.f * std::floor(u * 0.5f);  // [0, 2)
      return t <= 1.f ? t : 2.f - t;
    }
  }
  return u;
}
}  // namespace

Vec2 ImageTexture::lookupUv(Vec2 uv, UvDerivatives& d) const {
  if (transformed_) {
    const glm::mat2 lin(transform_);
    uv = Vec2(transform_ * Vec3(uv, 1.f));
    d.dUVdx = lin * d.dUVdx;
    d.dUVdy = lin * d.dUVdy;
  }
  if (wrapU_ != TextureWrap::Repeat) uv.x = wrapCoord(uv.x, wrapU_, mip_->width(0));
  if (wrapV_ != TextureWrap::Repeat) uv.y = wrapCoord(uv.y, wrapV_, mip_->height(0));
  return uv;
}

Color ImageTexture::evaluate(Vec2 uv, const UvDerivatives& dIn, TextureFilter filter) const {
  UvDerivatives d = dIn;
  uv = lookupUv(uv, d);
  Color c;
  switch (filter) {
    case TextureFilter::Nearest: c = mip_->nearest(uv, 0); break;
    case TextureFilter::Bilinear: c = mip_->bilinear(uv, 0); break;
    case TextureFilter::Bicubic: c = mip_->bicubic(uv, 0); break;
    case TextureFilter::Trilinear: c = mip_->trilinear(uv, d); break;
    default: c = mip_->bilinear(uv, 0);
  }
  return c * factor_;
}

std::shared_ptr<const MipMap> TextureCache::load(const std::filesystem::path& file, bool data, ImageChannels channels,
                                                 std::string_view name) {
  return load(file, nullptr, data, channels, name);
}

std::shared_ptr<const MipMap> TextureCache::load(const std::filesystem::path& name, const std::string& bytes, bool data,
                                                 ImageChannels channels) {
  return load(name, &bytes, data, channels, {});
}

TextureCache::Key TextureCache::keyOf(const std::filesystem::path& file, bool data, ImageChannels channels) {
  return {file.lexically_normal(), int(data) + 2 * int(channels)};
}

std::shared_ptr<const MipMap> TextureCache::decode(const std::filesystem::path& file, const std::string* bytes,
                                                   bool data, ImageChannels channels, std::string_view name,
                                                   int threads) const {
  // The texels and their mips are charged before they are allocated, from the opened file's own
  // header: a file larger than its estimate said stops here, not after the allocation.
  const auto reserve = [&](std::size_t level0) {
    if (budget_)
      budget_->charge(level0 + level0 / 3 + 64,
                      "texture " + (name.empty() ? file.filename().string() : std::string(name)));
  };
  std::optional<AlphaSource> alpha;
  if (channels != ImageChannels::Rgb)
    alpha = channels == ImageChannels::Alpha ? AlphaSource::Alpha : AlphaSource::AlphaOrGrey;
  try {
    TexelImage texels =
        bytes ? decodeTexels(*bytes, data, alpha, reserve) : readTexels(file, data, alpha, reserve, name);
    return std::make_shared<const MipMap>(std::move(texels), threads);
  } catch (const SceneError&) {
    throw;
  } catch (const Error& e) {
    throw Error("texture " + (name.empty() ? file.string() : std::string(name)) + ": " + e.what());
  }
}

std::shared_ptr<const MipMap> TextureCache::load(const std::filesystem::path& file, const std::string* bytes, bool data,
                                                 ImageChannels channels, std::string_view name) {
  const Key key = keyOf(file, data, channels);
  auto it = mips_.find(key);
  if (it != mips_.end()) return it->second;
  auto mip = decode(file, bytes, data, channels, name, threads_);
  mips_.emplace(key, mip);
  return mip;
}

void TextureCache::preload(const std::vector<const ColorDesc*>& descs) {
  std::vector<const ColorDesc*> todo;
  std::vector<Key> keys;
  for (const ColorDesc* d : descs) {
    if (!d || d->kind != ColorDesc::Kind::Image) continue;
    const Key key = keyOf(d->file, d->data, d->channels);
    if (mips_.count(key) || std::find(keys.begin(), keys.end(), key) != keys.end()) continue;
    keys.push_back(key);
    todo.push_back(d);
  }
  if (todo.empty()) return;
  // Files in parallel (a PNG decodes on one thread), each one's mips on one thread too; a single file
  // builds its mips on every thread instead.
  const bool many = todo.size() > 1;
  std::vector<std::shared_ptr<const MipMap>> out(todo.size());
  std::vector<std::exception_ptr> errors(todo.size());
  parallelFor(int(todo.size()), many ? threads_ : 1, [&](int i) {
    const ColorDesc& d = *todo[std::size_t(i)];
    try {
      out[std::size_t(i)] = decode(d.file, d.bytes.get(), d.data, d.channels, d.name, many ? 1 : threads_);
    } catch (...) {
      errors[std::size_t(i)] = std::current_exception();
    }
  });
  for (std::size_t i = 0; i < todo.size(); ++i) {
    if (errors[i]) std::rethrow_exception(errors[i]);
    mips_.emplace(keys[i], std::move(out[i]));
  }
}

std::unique_ptr<Texture> makeTexture(const ColorDesc& desc, TextureCache& cache) {
  switch (desc.kind) {
    case ColorDesc::Kind::Constant: return nullptr;
    case ColorDesc::Kind::Checker:
      return std::make_unique<CheckerTexture>(desc.checker_scale, desc.checker_a, desc.checker_b, desc.filter);
    case ColorDesc::Kind::Image:
      return std::make_unique<ImageTexture>(
          desc.bytes ? cache.load(desc.file, *desc.bytes, desc.data, desc.channels)
                     : cache.load(desc.file, desc.data, desc.channels, desc.name),
          desc);
  }
  return nullptr;
}

std::unique_ptr<Texture> makeTexture(const ColorDesc& desc) {
  TextureCache cache;
  return makeTexture(desc, cache);
}

}  // namespace lucent
