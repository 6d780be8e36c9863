#pragma once
// Textures with their mip chains, built once per job and shared by the path tracer and the rasterizer.
// Image textures are read once (through image/ImageIO) into a MipMap; several textures naming the same
// file share one MipMap through a TextureCache (MaterialSet owns one per job).
#include <filesystem>
#include <map>
#include <cstdint>
#include <memory>
#include <string>
#include <string_view>
#include <vector>

#include "renderer/core/Counters.h"
#include "renderer/core/Math.h"
#include "renderer/core/MemoryBudget.h"
#include "renderer/image/Film.h"
#include "renderer/image/ImageIO.h"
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
//
// Compact storage (issue 27): texels are kept as the file had them, not as 12-byte floats. An 8-bit
// file stays bytes (its codes decoded at lookup through a 256-entry table: sRGB for colour, linear for
// data and coverage, each entry exactly what a float decode of the file gave, so level 0 looks up bit
// for bit as before); 16-bit and float files are kept as halves; a grey file (or an RGB file whose
// channels are equal) as one channel. The mips are in the same form (bytes: box-filtered in linear
// light, then re-encoded to the nearest code, within half a code of the float mip), so the whole chain
// is at most 4/3 of level 0: a 4096x4096 grey PNG takes 22 MB, not 268. Images built in memory (tests,
// derived maps) keep floats.
class MipMap {
public:
  enum class Format : std::uint8_t { Byte, Half, Float };
  explicit MipMap(Image level0);  // float texels; throws Error for an empty, malformed or non-finite image
  // The compact form of a file's texels (image/ImageIO.h readTexels); the mips are built on `threads`
  // (0 = all cores).
  explicit MipMap(TexelImage level0, int threads = 0);

  int levels() const { return static_cast<int>(levels_.size()); }
  int width(int level) const { return levels_[clampLevel(level)].width; }
  int height(int level) const { return levels_[clampLevel(level)].height; }
  int channels() const { return channels_; }  // 1 (grey: every lookup returns equal channels) or 3
  Format format() const { return format_; }
  std::size_t bytes() const;  // what the texels of every level take
  // A level as floats (for maps derived from this one, and tests).
  Image decodeLevel(int level) const;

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

  // What the texels of a width x height image take with every mip level, in `format` with `channels`
  // (the memory estimate of a job, render/MemoryEstimate.h, uses this from file headers).
  static std::size_t storageBytes(int width, int height, int channels, Format format);

  struct Level {
    int width = 0, height = 0;
    const void* data = nullptr;  // width * height * channels elements of the format
  };

private:
  int clampLevel(int l) const { return std::clamp(l, 0, static_cast<int>(levels_.size()) - 1); }
  // Calls f with a typed view of the chain (the lookups are templates on it: one switch per lookup).
  template <class F>
  decltype(auto) visit(F&& f) const;
  void buildMips(int threads);

  std::vector<Level> levels_;
  Format format_ = Format::Float;
  int channels_ = 3;
  const float* table_ = nullptr;  // Byte: code -> linear value
  bool srgb_ = false;             // Byte: the codes are sRGB (re-encoding of the mips)
  // Level 0 (moved in from the file's texels, no copy) and the mips, in the format's element type.
  std::vector<std::uint8_t> bytes0_, bytesMips_;
  std::vector<std::uint16_t> halves0_, halvesMips_;
  std::vector<float> floats0_, floatsMips_;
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
  TextureCache() = default;
  // Texels are charged to `budget` before they are allocated (nullptr: no budget); files are decoded
  // and their mips built on `threads` (0 = all cores).
  explicit TextureCache(MemoryBudget* budget, int threads = 0) : budget_(budget), threads_(threads) {}
  // `channels`: colour, or the file's alpha (ImageChannels, scene/SceneDesc.h).
  // `name`: the file's logical name (messages; its extension tells the format where its bytes do not).
  std::shared_ptr<const MipMap> load(const std::filesystem::path& file, bool data = false,
                                     ImageChannels channels = ImageChannels::Rgb,
                                     std::string_view name = {});  // throws Error
  // Embedded image bytes (decoded from memory), cached under `name` like a file.
  std::shared_ptr<const MipMap> load(const std::filesystem::path& name, const std::string& bytes, bool data = false,
                                     ImageChannels channels = ImageChannels::Rgb);
  // Loads the images of `descs` (constants and checkers are skipped) at once: each file is decoded
  // on a thread of its own, up to the cache's threads, so that a scene of many textures is set up on
  // every core. Later load() calls of the same images are cache hits. Throws the first error.
  void preload(const std::vector<const ColorDesc*>& descs);

private:
  using Key = std::pair<std::filesystem::path, int>;
  static Key keyOf(const std::filesystem::path& file, bool data, ImageChannels channels);
  std::shared_ptr<const MipMap> decode(const std::filesystem::path& file, const std::string* bytes, bool data,
                                       ImageChannels channels, std::string_view name, int threads) const;
  std::shared_ptr<const MipMap> load(const std::filesystem::path& file, const std::string* bytes, bool data,
                                     ImageChannels channels, std::string_view name);
  // Keyed by file and decoding (one file may be read as colour by one material, as data or as alpha
  // by another): decoding = data + 2 * channels.
  std::map<Key, std::shared_ptr<const MipMap>> mips_;
  MemoryBudget* budget_ = nullptr;
  int threads_ = 0;
};

// Builds the texture for a colour parameter; constant colours give nullptr (callers use the value).
// With a cache, image files are shared with every other texture built through that cache.
std::unique_ptr<Texture> makeTexture(const ColorDesc& desc);
std::unique_ptr<Texture> makeTexture(const ColorDesc& desc, TextureCache& cache);

}  // namespace lucent
