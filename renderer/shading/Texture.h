#pragma once
// Textures with their mip chains, built once per job and shared by the path tracer and the rasterizer.
// Image textures are read once (through image/ImageIO) into a MipMap; several textures naming the same
// file share one MipMap through a TextureCache (MaterialSet owns one per job).
#include <filesystem>
#include <map>
#include <memory>
#include <string>
#include <string_view>
#include <vector>

#include "renderer/core/Counters.h"
#include "renderer/core/Math.h"
#include "renderer/image/Film.h"
#include "renderer/scene/SceneDesc.h"

namespace lucent {

// Screen-space derivatives of the uv coordinates at a lookup, in uv units per pixel. All zero (the
// default) means "no footprint": trilinear falls back to the finest level.
struct UvDerivatives {
  Vec2 dUVdx{0.f};
  Vec2 dUVdy{0.f};
};

// Image texture with a mip chain (box-filtered 2x2 reduction; odd sizes fold the last row/column into
// the previous texel's box so non-power-of-two sizes lose no energy). Level 0 is the image; every level
// halves (rounding down, at least 1) until 1x1. Wrapping: repeat. uv (0,0) is the image's top-left
// corner ... (1,1) its bottom-right; texel centres at (i + 0.5) / size.
class MipMap {
public:
  explicit MipMap(Image level0);  // throws Error for an empty or malformed image

  int levels() const { return static_cast<int>(levels_.size()); }
  int width(int level) const { return levels_[clampLevel(level)].width; }
  int height(int level) const { return levels_[clampLevel(level)].height; }
  const Image& level(int level) const { return levels_[clampLevel(level)]; }

  // Texel with repeat wrapping of integer coordinates.
  Color texel(int level, int x, int y) const;
  Color nearest(Vec2 uv, int level = 0) const;
  Color bilinear(Vec2 uv, int level = 0) const;
  Color bicubic(Vec2 uv, int level = 0) const;  // Catmull-Rom (interpolating; may over/undershoot)
  // Trilinear: bilinear in the two levels around D = mipLevel(d), blended linearly.
  Color trilinear(Vec2 uv, const UvDerivatives& d) const;
  // D = log2 of the larger uv-derivative length in level-0 texels (OpenGL 4.6 §8.14), clamped to
  // [0, levels-1]. Always finite: zero/NaN derivatives give 0, Inf gives the coarsest level.
  float mipLevel(const UvDerivatives& d) const;
  Color average() const;  // the 1x1 level

private:
  int clampLevel(int l) const { return std::clamp(l, 0, static_cast<int>(levels_.size()) - 1); }
  std::vector<Image> levels_;
};

class Texture {
public:
  virtual ~Texture() = default;
  // Filtered colour at uv (wrapping: repeat) with the texture's own filter.
  virtual Color evaluate(Vec2 uv, const UvDerivatives& d) const { return evaluate(uv, d, filter_); }
  // The same with a filter override (tests, raster experiments).
  virtual Color evaluate(Vec2 uv, const UvDerivatives& d, TextureFilter filter) const = 0;
  TextureFilter filter() const { return filter_; }
  virtual const MipMap* mipMap() const { return nullptr; }  // image textures only
  virtual Color average() const = 0;                        // mean colour over [0,1]^2

protected:
  explicit Texture(TextureFilter filter) : filter_(filter) {}
  TextureFilter filter_;
};

// Procedural checker: cell (floor(u*scale) + floor(v*scale)) even -> a, odd -> b. With non-zero
// derivatives (and filter != nearest) it is box-filtered analytically over the pixel footprint.
class CheckerTexture final : public Texture {
public:
  CheckerTexture(float scale, Color a, Color b, TextureFilter filter);
  Color evaluate(Vec2 uv, const UvDerivatives& d, TextureFilter filter) const override;
  using Texture::evaluate;
  Color average() const override { return 0.5f * (a_ + b_); }

private:
  float scale_;
  Color a_, b_;
};

class ImageTexture final : public Texture {
public:
  ImageTexture(std::shared_ptr<const MipMap> mip, TextureFilter filter);
  // With the imported-texture options of `desc` (factor, uv transform, wrap modes).
  ImageTexture(std::shared_ptr<const MipMap> mip, const ColorDesc& desc);
  Color evaluate(Vec2 uv, const UvDerivatives& d, TextureFilter filter) const override;
  using Texture::evaluate;
  const MipMap* mipMap() const override { return mip_.get(); }
  Color average() const override { return mip_->average(); }

private:
  Vec2 lookupUv(Vec2 uv, UvDerivatives& d) const;
  std::shared_ptr<const MipMap> mip_;
  Color factor_{1.f};
  glm::mat3 transform_{1.f};
  bool transformed_ = false;
  TextureWrap wrapU_ = TextureWrap::Repeat, wrapV_ = TextureWrap::Repeat;
};

// Mip chains by file, so that a file used by several materials is read and reduced once per job.
class TextureCache {
public:
  // `channels`: colour, or the file's alpha (ImageChannels, scene/SceneDesc.h).
  // `name`: the file's logical name (messages; its extension tells the format where its bytes do not).
  std::shared_ptr<const MipMap> load(const std::filesystem::path& file, bool data = false,
                                     ImageChannels channels = ImageChannels::Rgb,
                                     std::string_view name = {});  // throws Error
  // Embedded image bytes (decoded from memory), cached under `name` like a file.
  std::shared_ptr<const MipMap> load(const std::filesystem::path& name, const std::string& bytes, bool data = false,
                                     ImageChannels channels = ImageChannels::Rgb);

private:
  std::shared_ptr<const MipMap> load(const std::filesystem::path& file, const std::string* bytes, bool data,
                                     ImageChannels channels, std::string_view name);
  // Keyed by file and decoding (one file may be read as colour by one material, as data or as alpha
  // by another): decoding = data + 2 * channels.
  std::map<std::pair<std::filesystem::path, int>, std::shared_ptr<const MipMap>> mips_;
};

// Builds the texture for a colour parameter; constant colours give nullptr (callers use the value).
// With a cache, image files are shared with every other texture built through that cache.
std::unique_ptr<Texture> makeTexture(const ColorDesc& desc);
std::unique_ptr<Texture> makeTexture(const ColorDesc& desc, TextureCache& cache);

}  // namespace lucent
