#include <catch2/catch.hpp>

#include <unistd.h>

#include <cmath>
#include <filesystem>
#include <fstream>

#include "renderer/core/Error.h"
#include "renderer/core/Rng.h"
#include "renderer/image/ImageIO.h"

using namespace lucent;
namespace fs = std::filesystem;

namespace {
struct TempDir {
  fs::path path;
  TempDir() {
    std::string tmpl = (fs::temp_directory_path() / "lucent-image-test-XXXXXX").string();
    path = ::mkdtemp(tmpl.data());
  }
  ~TempDir() {
    std::error_code ec;
    fs::remove_all(path, ec);
  }
};

Image randomImage(int w, int h, float scale, std::uint64_t seed) {
  Image img = Image::make(w, h);
  Pcg32 rng(seed);
  for (float& v : img.rgb) v = rng.uniform() * scale;
  return img;
}
}  // namespace

TEST_CASE("sRGB transfer functions are the exact piecewise curves", "[imageio]") {
  CHECK(srgbToLinear(0.f) == 0.f);
  CHECK(srgbToLinear(1.f) == Approx(1.f).epsilon(1e-6));
  CHECK(srgbToLinear(0.5f) == Approx(0.21404114f).epsilon(1e-6));
  CHECK(srgbToLinear(0.04045f) == Approx(0.04045f / 12.92f).epsilon(1e-6));
  CHECK(linearToSrgb(0.0031308f) == Approx(0.04045f).epsilon(1e-4));
  CHECK(linearToSrgb(0.18f) == Approx(0.46135613f).epsilon(1e-5));
  for (int i = 0; i <= 1000; ++i) {
    const float v = float(i) / 1000.f;
    CHECK(srgbToLinear(linearToSrgb(v)) == Approx(v).margin(1e-6));
  }
}

TEST_CASE("formatFromPath knows png and exr only", "[imageio]") {
  CHECK(formatFromPath("a/b.png") == ImageFormat::Png);
  CHECK(formatFromPath("x.EXR") == ImageFormat::Exr);
  CHECK_THROWS_AS(formatFromPath("x.jpg"), SceneError);
  CHECK_THROWS_AS(formatFromPath("noext"), SceneError);
}

TEST_CASE("EXR encode and read back gives exactly the same floats", "[imageio]") {
  TempDir dir;
  Image img = randomImage(37, 21, 100.f, 1);
  img.set(0, 0, Color(1e-30f, 65504.f * 4.f, 0.f));  // beyond half range: must be stored as float
  const fs::path file = dir.path / "out.exr";
  writeImageAtomic(file, img);
  const Image back = readImage(file);
  REQUIRE(back.width == img.width);
  REQUIRE(back.height == img.height);
  CHECK(back.rgb == img.rgb);
  const Image decoded = decodeImage(encodeImage(img, ImageFormat::Exr));
  CHECK(decoded.rgb == img.rgb);
}

TEST_CASE("PNG encode and read back is within 1/255 after sRGB, clamped to [0,1]", "[imageio]") {
  TempDir dir;
  Image img = randomImage(16, 9, 1.f, 2);
  img.set(0, 0, Color(2.f, -1.f, std::nanf("")));
  const fs::path file = dir.path / "out.png";
  writeImageAtomic(file, img);
  const Image back = readImage(file);
  REQUIRE(back.width == 16);
  REQUIRE(back.height == 9);
  CHECK(back.at(0, 0) == Color(1.f, 0.f, 0.f));
  float worst = 0.f;
  for (std::size_t i = 3; i < img.rgb.size(); ++i)
    worst = std::max(worst, std::abs(linearToSrgb(back.rgb[i]) - linearToSrgb(img.rgb[i])));
  CHECK(worst <= 0.5f / 255.f + 1e-5f);
  // Rows are not flipped: the first row written is the first row read.
  Image grad = Image::make(2, 2);
  grad.set(0, 0, Color(1.f));
  const Image g = decodeImage(encodeImage(grad, ImageFormat::Png));
  CHECK(g.at(0, 0) == Color(1.f));
  CHECK(g.at(1, 1) == Color(0.f));
}

TEST_CASE("writeImageAtomic replaces the file and leaves no temporary behind", "[imageio]") {
  TempDir dir;
  const fs::path file = dir.path / "img.png";
  writeImageAtomic(file, randomImage(4, 4, 1.f, 3));
  writeImageAtomic(file, randomImage(8, 2, 1.f, 4));
  CHECK(readImage(file).width == 8);
  int entries = 0;
  for (const auto& e : fs::directory_iterator(dir.path)) {
    (void)e;
    ++entries;
  }
  CHECK(entries == 1);
  CHECK_THROWS_AS(writeImageAtomic(dir.path / "missing-dir" / "x.png", randomImage(2, 2, 1.f, 5)), Error);
  CHECK_THROWS_AS(encodeImage(Image{}, ImageFormat::Png), Error);
}

TEST_CASE("readImage rejects missing and non-image files", "[imageio]") {
  TempDir dir;
  CHECK_THROWS_AS(readImage(dir.path / "nope.png"), Error);
  const fs::path junk = dir.path / "junk.png";
  std::ofstream(junk) << "this is not a png";
  CHECK_THROWS_AS(readImage(junk), Error);
  CHECK_THROWS_AS(decodeImage("garbage"), Error);
}

TEST_CASE("shrinkImage box-filters to the longer side, readImageShrunk gives the same bits strip by strip",
          "[imageio]") {
  // 2x2 blocks of a 4x2 image: each output pixel is its block's mean.
  Image small = Image::make(4, 2);
  for (int y = 0; y < 2; ++y)
    for (int x = 0; x < 4; ++x) small.set(x, y, Color(float(x + 4 * y), 1.f, 0.f));
  const Image half = shrinkImage(small, 2);
  REQUIRE(half.width == 2);
  REQUIRE(half.height == 1);
  CHECK(half.at(0, 0).x == Approx((0 + 1 + 4 + 5) / 4.0));
  CHECK(half.at(1, 0).x == Approx((2 + 3 + 6 + 7) / 4.0));
  CHECK(half.at(1, 0).y == 1.f);
  CHECK(shrinkImage(small, 8).width == 4);  // never enlarged

  // Uneven ratios (blocks of 2 and 3 rows and columns), from an EXR and from an sRGB PNG.
  TempDir dir;
  const Image img = randomImage(251, 97, 4.f, 3);
  for (const char* name : {"a.exr", "a.png"}) {
    const fs::path file = dir.path / name;
    writeImageAtomic(file, img);
    const Image full = readImage(file);
    for (const int size : {96, 40, 1, 251, 300}) {
      const Image want = shrinkImage(full, size);
      const Image got = readImageShrunk(file, size);
      REQUIRE(got.width == want.width);
      REQUIRE(got.height == want.height);
      CHECK(got.rgb == want.rgb);
      CHECK(std::max(got.width, got.height) == std::min(size, 251));
    }
  }
  CHECK_THROWS_AS(readImageShrunk(dir.path / "missing.exr", 96), Error);
}
