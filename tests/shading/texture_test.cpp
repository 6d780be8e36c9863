#include <catch2/catch.hpp>

#include <cmath>
#include <filesystem>
#include <unistd.h>

#include "renderer/core/Error.h"
#include "renderer/core/Rng.h"
#include "renderer/image/ImageIO.h"
#include "renderer/shading/Texture.h"

using namespace lucent;

namespace {
Image ramp(int w, int h) {
  // Linear in x and y at texel centres: value = x + 10 y (continuous ramp, texel units).
  Image img = Image::make(w, h);
  for (int y = 0; y < h; ++y)
    for (int x = 0; x < w; ++x) img.set(x, y, Color(float(x), float(y), float(x + 10 * y)));
  return img;
}
Image checkerImage(int n) {
  Image img = Image::make(n, n);
  for (int y = 0; y < n; ++y)
    for (int x = 0; x < n; ++x) img.set(x, y, Color(float((x + y) % 2)));
  return img;
}
}  // namespace

TEST_CASE("nearest returns texel values - bilinear on a linear ramp is exact", "[texture]") {
  const MipMap mip(ramp(16, 8));
  for (int y = 0; y < 8; ++y)
    for (int x = 0; x < 16; ++x) {
      const Vec2 uv((x + 0.5f) / 16.f, (y + 0.5f) / 8.f);
      CHECK(mip.nearest(uv) == Color(float(x), float(y), float(x + 10 * y)));
      CHECK(mip.nearest(uv + Vec2(0.4f / 16.f, -0.4f / 8.f)) == Color(float(x), float(y), float(x + 10 * y)));
      CHECK(mip.bilinear(uv) == Color(float(x), float(y), float(x + 10 * y)));
    }
  // Between texel centres (away from the wrap seam) bilinear reproduces the ramp exactly.
  Pcg32 rng(3);
  for (int i = 0; i < 1000; ++i) {
    const float tx = 0.5f + 14.f * rng.uniform(), ty = 0.5f + 6.f * rng.uniform();  // texel coords
    const Color c = mip.bilinear(Vec2(tx / 16.f, ty / 8.f));
    CHECK(c.x == Approx(tx - 0.5f).margin(1e-4));
    CHECK(c.y == Approx(ty - 0.5f).margin(1e-4));
    // Catmull-Rom reproduces linear functions too (away from the seam by two texels).
    if (tx > 1.5f && tx < 13.5f && ty > 1.5f && ty < 5.5f) {
      const Color b = mip.bicubic(Vec2(tx / 16.f, ty / 8.f));
      CHECK(b.z == Approx(tx - 0.5f + 10.f * (ty - 0.5f)).margin(1e-3));
    }
  }
  // Wrap = repeat: u and u + k give the same colour.
  const Color w0 = mip.bilinear(Vec2(0.3f, 0.6f)), w1 = mip.bilinear(Vec2(3.3f, -1.4f));
  CHECK(glm::length(w0 - w1) < 1e-4f);  // up to the float rounding of 3.3 - 3
  CHECK(mip.nearest(Vec2(-0.01f, 0.5f)) == mip.nearest(Vec2(0.99f, 0.5f)));
}

TEST_CASE("mip chain: non-power-of-two sizes halve down to 1x1 and keep the mean", "[texture]") {
  Image img = Image::make(37, 10);
  Pcg32 rng(9);
  double mean = 0;
  for (float& v : img.rgb) v = rng.uniform(), mean += v;
  mean /= img.rgb.size();
  const MipMap mip(img);
  const int expectedW[] = {37, 18, 9, 4, 2, 1};
  const int expectedH[] = {10, 5, 2, 1, 1, 1};
  REQUIRE(mip.levels() == 6);
  for (int l = 0; l < 6; ++l) {
    CHECK(mip.width(l) == expectedW[l]);
    CHECK(mip.height(l) == expectedH[l]);
    double m = 0;
    const Image level = mip.decodeLevel(l);
    for (float v : level.rgb) m += v;
    m /= level.rgb.size();
    CHECK(m == Approx(mean).epsilon(1e-5));
  }
  CHECK(mip.average().x == Approx(mip.decodeLevel(5).at(0, 0).x));
  CHECK(MipMap(Image::make(1, 1)).levels() == 1);
  CHECK(MipMap(Image::make(1, 7)).levels() == 3);
  CHECK_THROWS_AS(MipMap(Image{}), Error);
  Image bad = Image::make(2, 2);
  bad.rgb[0] = std::nanf("");
  CHECK_THROWS_AS(MipMap(bad), Error);
}

TEST_CASE("mip_extreme_derivs: level finite and clamped for 0, 1e-30, 1e30, Inf, NaN", "[texture]") {
  const MipMap mip(checkerImage(64));  // 7 levels
  const float inf = std::numeric_limits<float>::infinity(), nan = std::nanf("");
  const float values[] = {0.f, 1e-30f, -1e-30f, 1e30f, -1e30f, inf, -inf, nan};
  for (float a : values)
    for (float b : values) {
      const UvDerivatives d{Vec2(a, b), Vec2(b, a)};
      const float D = mip.mipLevel(d);
      INFO(a << " " << b << " -> " << D);
      REQUIRE(std::isfinite(D));
      REQUIRE(D >= 0.f);
      REQUIRE(D <= float(mip.levels() - 1));
      REQUIRE(isFinite(mip.trilinear(Vec2(0.3f, 0.7f), d)));
    }
  CHECK(mip.mipLevel({Vec2(0.f), Vec2(0.f)}) == 0.f);
  CHECK(mip.mipLevel({Vec2(1e30f, 0.f), Vec2(0.f)}) == 6.f);
  CHECK(mip.mipLevel({Vec2(inf, 0.f), Vec2(0.f)}) == 6.f);
  // OpenGL §8.14: D = log2 of the larger derivative length in texels.
  CHECK(mip.mipLevel({Vec2(4.f / 64.f, 0.f), Vec2(0.f, 1.f / 64.f)}) == Approx(2.f));
  CHECK(mip.mipLevel({Vec2(3.f / 64.f, 4.f / 64.f), Vec2(0.f)}) == Approx(std::log2(5.f)));
  // NaN uv: still a texel.
  CHECK(isFinite(mip.bilinear(Vec2(nan, inf))));
  CHECK(isFinite(mip.bicubic(Vec2(1e30f, -1e30f))));
}

TEST_CASE("trilinear of a checker at extreme minification is the mean grey", "[texture]") {
  const MipMap mip(checkerImage(256));
  Pcg32 rng(4);
  for (int i = 0; i < 100; ++i) {
    const Vec2 uv(rng.uniform() * 10.f, rng.uniform() * 10.f);
    const UvDerivatives far{Vec2(0.5f, 0.f), Vec2(0.f, 0.3f)};  // a pixel covers half the texture
    CHECK(mip.trilinear(uv, far).x == Approx(0.5f).margin(1e-5));
    // Magnified, trilinear is bilinear at level 0.
    CHECK(mip.trilinear(uv, {}).x == Approx(mip.bilinear(uv, 0).x));
  }
  // Grazing-angle footprint (anisotropic: long in v); the larger axis decides -> no moire, mean grey.
  const UvDerivatives grazing{Vec2(1.f / 256.f, 0.f), Vec2(0.f, 300.f / 256.f)};
  double acc = 0.0, worst = 0.0;
  for (int i = 0; i < 1000; ++i) {
    const float v = mip.trilinear(Vec2(rng.uniform(), rng.uniform()), grazing).x;
    acc += v;
    worst = std::max(worst, std::abs(double(v) - 0.5));
  }
  CHECK(acc / 1000 == Approx(0.5).margin(1e-3));
  CHECK(worst < 0.01);
}

TEST_CASE("procedural checker: cells, box-filtered average, repeat", "[texture]") {
  const CheckerTexture tex(4.f, Color(0.f), Color(1.f), TextureFilter::Bilinear);
  CHECK(tex.evaluate(Vec2(0.1f, 0.1f), {}).x == 0.f);
  CHECK(tex.evaluate(Vec2(0.3f, 0.1f), {}).x == 1.f);
  CHECK(tex.evaluate(Vec2(0.3f, 0.3f), {}).x == 0.f);
  CHECK(tex.evaluate(Vec2(-0.1f, 0.1f), {}).x == 1.f);
  // A footprint of many cells averages to the mean; one of exactly one cell centred on a corner too.
  const UvDerivatives wide{Vec2(3.f, 0.f), Vec2(0.f, 5.f)};
  CHECK(tex.evaluate(Vec2(0.123f, 0.77f), wide).x == Approx(0.5f).margin(0.02));
  const UvDerivatives cell{Vec2(0.125f, 0.f), Vec2(0.f, 0.125f)};  // total width 2 * 0.125 * 4 = 1 cell
  CHECK(tex.evaluate(Vec2(0.25f, 0.25f), cell).x == Approx(0.5f).margin(1e-5));
  // Inside a cell with a small footprint: the cell's own colour.
  const UvDerivatives tiny{Vec2(1e-4f, 0.f), Vec2(0.f, 1e-4f)};
  CHECK(tex.evaluate(Vec2(0.3f, 0.1f), tiny).x == Approx(1.f));
  // Nearest ignores the footprint.
  CHECK(tex.evaluate(Vec2(0.3f, 0.1f), wide, TextureFilter::Nearest).x == 1.f);
  const float nan = std::nanf(""), inf = std::numeric_limits<float>::infinity();
  CHECK(isFinite(tex.evaluate(Vec2(nan, 0.2f), {Vec2(nan), Vec2(inf)})));
  CHECK(tex.average() == Color(0.5f));
}

TEST_CASE("image textures are read once and shared through the cache", "[texture]") {
  const auto dir = std::filesystem::temp_directory_path() / ("lucent-tex-" + std::to_string(::getpid()));
  std::filesystem::create_directories(dir);
  writeImageAtomic(dir / "ramp.exr", ramp(8, 4));
  ColorDesc desc;
  desc.kind = ColorDesc::Kind::Image;
  desc.file = dir / "ramp.exr";
  desc.filter = TextureFilter::Nearest;
  TextureCache cache;
  const auto a = makeTexture(desc, cache);
  desc.filter = TextureFilter::Trilinear;
  const auto b = makeTexture(desc, cache);
  REQUIRE(a);
  REQUIRE(b);
  CHECK(a->mipMap() == b->mipMap());
  CHECK(a->mipMap()->levels() == 4);
  CHECK(a->evaluate(Vec2(2.5f / 8.f, 1.5f / 4.f), {}) == Color(2.f, 1.f, 12.f));
  CHECK(a->evaluate(Vec2(2.5f / 8.f, 1.5f / 4.f), {}, TextureFilter::Bilinear) == Color(2.f, 1.f, 12.f));
  CHECK(b->filter() == TextureFilter::Trilinear);
  ColorDesc constant;
  CHECK(makeTexture(constant) == nullptr);
  desc.file = dir / "missing.png";
  CHECK_THROWS_AS(makeTexture(desc, cache), Error);
  std::filesystem::remove_all(dir);
}
