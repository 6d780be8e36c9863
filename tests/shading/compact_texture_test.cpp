// Compact textures (issue 27): 8-bit files stay bytes (level 0 looks up bit for bit what the float
// decode gave), grey files take one channel, 16-bit and float files are halves, every chain is at most
// 4/3 of its level 0, and a job's memory budget stops a texture before its texels are allocated.
#include <catch2/catch.hpp>
#include <OpenImageIO/imageio.h>

#include <cmath>
#include <filesystem>
#include <random>
#include <unistd.h>

#include "renderer/core/Error.h"
#include "renderer/core/Half.h"
#include "renderer/core/MemoryBudget.h"
#include "renderer/image/ImageIO.h"
#include "renderer/shading/Texture.h"

using namespace lucent;
namespace fs = std::filesystem;

namespace {

struct Dir {
  fs::path path = fs::temp_directory_path() / ("lucent-compact-" + std::to_string(::getpid()));
  Dir() { fs::create_directories(path); }
  ~Dir() {
    std::error_code ec;
    fs::remove_all(path, ec);
  }
};

// A w x h file of `nch` channels of `type` with pseudo-random values (seeded), or equal channels.
template <class T>
void writeFile(const fs::path& p, int w, int h, int nch, OIIO::TypeDesc type, bool grey, unsigned seed) {
  std::mt19937 rng(seed);
  std::vector<T> px(std::size_t(w) * h * nch);
  for (std::size_t i = 0; i < px.size(); i += nch) {
    const T v = T(rng() % (std::is_same_v<T, std::uint8_t> ? 256u : 65536u));
    for (int c = 0; c < nch; ++c) px[i + c] = grey ? v : T(rng() % (std::is_same_v<T, std::uint8_t> ? 256u : 65536u));
  }
  auto out = OIIO::ImageOutput::create(p.string());
  REQUIRE(out);
  REQUIRE(out->open(p.string(), OIIO::ImageSpec(w, h, nch, type)));
  REQUIRE(out->write_image(type, px.data()));
  REQUIRE(out->close());
}

}  // namespace

TEST_CASE("half: every finite half round-trips - floats round to nearest even and clamp to the finite range",
          "[texture][half]") {
  for (std::uint32_t h = 0; h < 0x10000u; ++h) {
    if ((h & 0x7c00u) == 0x7c00u) continue;  // Inf / NaN are never stored
    const float f = halfToFloat(std::uint16_t(h));
    REQUIRE(floatToHalf(f) == (h == 0x8000u ? 0x8000u : h));
  }
  std::mt19937 rng(1);
  std::uniform_real_distribution<float> e(-26.f, 16.f);
  for (int i = 0; i < 200000; ++i) {
    const float v = std::ldexp(1.f + float(rng() % 1000000) / 1e6f, int(e(rng))) * (rng() % 2 ? 1.f : -1.f);
    const float r = halfToFloat(floatToHalf(v));
    // No half lies nearer to v than the one it rounds to.
    const std::uint16_t h = floatToHalf(v);
    for (int d : {-1, 1}) {
      const std::uint16_t n = std::uint16_t(h + d);
      if ((n & 0x7c00u) == 0x7c00u || ((h ^ n) & 0x8000u)) continue;
      REQUIRE(std::abs(double(halfToFloat(n)) - v) >= std::abs(double(r) - v));
    }
  }
  CHECK(halfToFloat(floatToHalf(1e9f)) == 65504.f);
  CHECK(halfToFloat(floatToHalf(-1e9f)) == -65504.f);
  CHECK(halfToFloat(floatToHalf(5.96e-8f)) == std::ldexp(1.f, -24));  // the smallest subnormal
}

TEST_CASE("compact textures: an 8-bit file stays bytes and looks up bit for bit what the float decode gave",
          "[texture][compact]") {
  Dir dir;
  const fs::path png = dir.path / "rgb.png";
  writeFile<std::uint8_t>(png, 37, 21, 3, OIIO::TypeDesc::UINT8, false, 5);
  for (const bool data : {false, true}) {
    const MipMap compact(readTexels(png, data, std::nullopt));
    const MipMap reference(readImage(png, data));  // floats, as before
    CHECK(compact.format() == MipMap::Format::Byte);
    CHECK(compact.channels() == 3);
    CHECK(compact.levels() == reference.levels());
    std::mt19937 rng(2);
    std::uniform_real_distribution<float> u(-2.f, 3.f);
    for (int i = 0; i < 2000; ++i) {
      const Vec2 uv(u(rng), u(rng));
      REQUIRE(compact.nearest(uv) == reference.nearest(uv));
      REQUIRE(compact.bilinear(uv) == reference.bilinear(uv));
      REQUIRE(compact.bicubic(uv) == reference.bicubic(uv));
    }
    // The mips: within half a code of the float chain (sRGB: in code space).
    for (int l = 1; l < compact.levels(); ++l)
      for (int y = 0; y < compact.height(l); ++y)
        for (int x = 0; x < compact.width(l); ++x) {
          const Color a = compact.texel(l, x, y), b = reference.texel(l, x, y);
          for (int c = 0; c < 3; ++c) {
            const float ea = data ? a[c] : linearToSrgb(a[c]), eb = data ? b[c] : linearToSrgb(b[c]);
            REQUIRE(std::abs(ea - eb) * 255.f <= 0.5001f);
          }
        }
  }
}

TEST_CASE("compact textures: grey files take one channel, 16-bit files halves, every chain at most 4/3 of level 0",
          "[texture][compact]") {
  Dir dir;
  const fs::path greyRgb = dir.path / "grey3.png", grey1 = dir.path / "grey1.png", deep = dir.path / "deep.png";
  writeFile<std::uint8_t>(greyRgb, 64, 48, 3, OIIO::TypeDesc::UINT8, true, 7);
  writeFile<std::uint8_t>(grey1, 64, 48, 1, OIIO::TypeDesc::UINT8, false, 8);
  writeFile<std::uint16_t>(deep, 64, 48, 3, OIIO::TypeDesc::UINT16, false, 9);
  for (const fs::path& p : {greyRgb, grey1}) {
    const MipMap m(readTexels(p, false, std::nullopt));
    const MipMap ref(readImage(p));
    CHECK(m.channels() == 1);
    CHECK(m.format() == MipMap::Format::Byte);
    for (int y = 0; y < 48; ++y)
      for (int x = 0; x < 64; ++x) REQUIRE(m.texel(0, x, y) == ref.texel(0, x, y));
    CHECK(m.bytes() <= 64 * 48 * 4 / 3 + 16);
  }
  const MipMap m16(readTexels(deep, false, std::nullopt));
  const MipMap ref16(readImage(deep));
  CHECK(m16.format() == MipMap::Format::Half);
  CHECK(m16.channels() == 3);
  for (int y = 0; y < 48; ++y)
    for (int x = 0; x < 64; ++x)
      for (int c = 0; c < 3; ++c) {
        const float a = m16.texel(0, x, y)[c], b = ref16.texel(0, x, y)[c];
        REQUIRE(std::abs(a - b) <= std::abs(b) * std::ldexp(1.f, -11) + 1e-7f);
      }
  CHECK(m16.bytes() == MipMap::storageBytes(64, 48, 3, MipMap::Format::Half));
  CHECK(MipMap::storageBytes(4096, 4096, 1, MipMap::Format::Byte) <= 4096u * 4096u * 4 / 3 + 1);
}

TEST_CASE("compact textures: coverage of an RGBA file is its alpha bytes, exact", "[texture][compact]") {
  Dir dir;
  const fs::path png = dir.path / "rgba.png";
  writeFile<std::uint8_t>(png, 16, 16, 4, OIIO::TypeDesc::UINT8, false, 11);
  const MipMap a(readTexels(png, true, AlphaSource::Alpha));
  const MipMap ref(readAlpha(png, AlphaSource::Alpha));
  CHECK(a.channels() == 1);
  for (int y = 0; y < 16; ++y)
    for (int x = 0; x < 16; ++x) REQUIRE(a.texel(0, x, y) == ref.texel(0, x, y));
}

TEST_CASE("compact textures: a texture past the job's memory budget stops before its texels are allocated",
          "[texture][compact][budget]") {
  Dir dir;
  const fs::path png = dir.path / "big.png";
  writeFile<std::uint8_t>(png, 512, 512, 3, OIIO::TypeDesc::UINT8, false, 12);
  ColorDesc desc;
  desc.kind = ColorDesc::Kind::Image;
  desc.file = png;
  MemoryBudget small(512 * 512);  // less than 3 channels
  TextureCache cache(&small);
  try {
    cache.preload({&desc});
    FAIL("loaded past the budget");
  } catch (const SceneError& e) {
    CHECK(e.kind() == SceneError::Kind::OverMemoryBudget);
    CHECK(std::string(e.what()).find("budget of 256.0 KiB") != std::string::npos);
  }
  CHECK(small.used() <= 512 * 512);
  MemoryBudget enough(4u << 20);
  TextureCache ok(&enough);
  ok.preload({&desc});
  CHECK(enough.used() >= MipMap::storageBytes(512, 512, 3, MipMap::Format::Byte));
  CHECK(makeTexture(desc, ok)->mipMap()->levels() == 10);
}
