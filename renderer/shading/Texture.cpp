#include "renderer/shading/Texture.h"

#include <cmath>
#include <string>

#include "renderer/core/Error.h"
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

// One reduction of a level: each output texel is the box average of the input area it covers, with
// fractional weights at the edges when the size is odd (w' = floor(w / 2)), so the mean is kept exactly.
Image reduce(const Image& in) {
  const int w = std::max(1, in.width / 2), h = std::max(1, in.height / 2);
  // Horizontal pass into tmp (w x in.height), then vertical.
  auto boxWeights = [](int nIn, int nOut, int o, int& first, int& last, float* wts) {
    const double s = double(nIn) / nOut, a = o * s, b = (o + 1) * s;
    first = int(std::floor(a));
    last = std::min(nIn - 1, int(std::ceil(b)) - 1);
    for (int i = first; i <= last; ++i) wts[i - first] = float((std::min(b, i + 1.0) - std::max(a, double(i))) / s);
  };
  std::vector<float> tmp(3 * std::size_t(w) * in.height);
  float wts[8];
  for (int x = 0; x < w; ++x) {
    int f, l;
    boxWeights(in.width, w, x, f, l, wts);
    for (int y = 0; y < in.height; ++y) {
      Color c(0.f);
      for (int i = f; i <= l; ++i) c += wts[i - f] * in.at(i, y);
      float* p = &tmp[3 * (std::size_t(y) * w + x)];
      p[0] = c.x, p[1] = c.y, p[2] = c.z;
    }
  }
  Image out = Image::make(w, h);
  for (int y = 0; y < h; ++y) {
    int f, l;
    boxWeights(in.height, h, y, f, l, wts);
    for (int x = 0; x < w; ++x) {
      Color c(0.f);
      for (int j = f; j <= l; ++j) {
        const float* p = &tmp[3 * (std::size_t(j) * w + x)];
        c += wts[j - f] * Color(p[0], p[1], p[2]);
      }
      out.set(x, y, c);
    }
  }
  return out;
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

MipMap::MipMap(Image level0) {
  if (level0.width <= 0 || level0.height <= 0 || level0.rgb.size() != 3 * level0.pixelCount())
    throw Error("texture: empty or malformed image");
  for (float v : level0.rgb)
    if (!std::isfinite(v)) throw Error("texture: image contains non-finite texels");
  levels_.push_back(std::move(level0));
  while (levels_.back().width > 1 || levels_.back().height > 1) levels_.push_back(reduce(levels_.back()));
}

Color MipMap::texel(int level, int x, int y) const {
  const Image& img = levels_[clampLevel(level)];
  return img.at(wrapIndex(x, img.width), wrapIndex(y, img.height));
}

Color MipMap::nearest(Vec2 uv, int level) const {
  const Image& img = levels_[clampLevel(level)];
  const int x = std::min(img.width - 1, int(wrapUnit(uv.x) * img.width));
  const int y = std::min(img.height - 1, int(wrapUnit(uv.y) * img.height));
  return img.at(x, y);
}

Color MipMap::bilinear(Vec2 uv, int level) const {
  level = clampLevel(level);
  const Image& img = levels_[level];
  const float x = wrapUnit(uv.x) * img.width - 0.5f, y = wrapUnit(uv.y) * img.height - 0.5f;
  const float x0f = std::floor(x), y0f = std::floor(y);
  const float fx = x - x0f, fy = y - y0f;
  const int x0 = int(x0f), y0 = int(y0f);
  return (1.f - fy) * ((1.f - fx) * texel(level, x0, y0) + fx * texel(level, x0 + 1, y0)) +
         fy * ((1.f - fx) * texel(level, x0, y0 + 1) + fx * texel(level, x0 + 1, y0 + 1));
}

Color MipMap::bicubic(Vec2 uv, int level) const {
  level = clampLevel(level);
  const Image& img = levels_[level];
  const float x = wrapUnit(uv.x) * img.width - 0.5f, y = wrapUnit(uv.y) * img.height - 0.5f;
  const float x0f = std::floor(x), y0f = std::floor(y);
  float wx[4], wy[4];
  catmullRom(x - x0f, wx);
  catmullRom(y - y0f, wy);
  const int x0 = int(x0f) - 1, y0 = int(y0f) - 1;
  Color c(0.f);
  for (int j = 0; j < 4; ++j) {
    Color row(0.f);
    for (int i = 0; i < 4; ++i) row += wx[i] * texel(level, x0 + i, y0 + j);
    c += wy[j] * row;
  }
  return c;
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
  const Color c0 = bilinear(uv, l0);
  if (t <= 0.f || l0 + 1 >= levels()) return c0;
  return (1.f - t) * c0 + t * bilinear(uv, l0 + 1);
}

Color MipMap::average() const { return levels_.back().at(0, 0); }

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

std::shared_ptr<const MipMap> TextureCache::load(const std::filesystem::path& file, const std::string* bytes, bool data,
                                                 ImageChannels channels, std::string_view name) {
  const auto key = std::make_pair(file.lexically_normal(), int(data) + 2 * int(channels));
  auto it = mips_.find(key);
  if (it != mips_.end()) return it->second;
  std::shared_ptr<const MipMap> mip;
  try {
    if (channels == ImageChannels::Rgb) {
      mip = std::make_shared<const MipMap>(bytes ? decodeImage(*bytes, data) : readImage(file, data, name));
    } else {
      const AlphaSource src = channels == ImageChannels::Alpha ? AlphaSource::Alpha : AlphaSource::AlphaOrGrey;
      mip = std::make_shared<const MipMap>(bytes ? decodeAlpha(*bytes, src) : readAlpha(file, src, name));
    }
  } catch (const SceneError&) {
    throw;
  } catch (const Error& e) {
    throw Error("texture " + (name.empty() ? file.string() : std::string(name)) + ": " + e.what());
  }
  mips_.emplace(key, mip);
  return mip;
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
