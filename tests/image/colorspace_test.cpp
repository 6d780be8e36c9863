// readImage honours the file's colour space. Files are written with OIIO directly (this test only), so
// that their oiio:ColorSpace tags are exactly what we want to read.
#include <catch2/catch.hpp>

#include <OpenImageIO/imageio.h>

#include <filesystem>
#include <unistd.h>

#include "renderer/image/ImageIO.h"

using namespace lucent;
namespace fs = std::filesystem;

namespace {
void writeRaw(const fs::path& file, int channels, OIIO::TypeDesc type, const void* pixels, const char* colorSpace) {
  OIIO::ImageSpec spec(2, 1, channels, type);
  if (colorSpace) spec.attribute("oiio:ColorSpace", colorSpace);
  auto out = OIIO::ImageOutput::create(file.string());
  REQUIRE(out);
  REQUIRE(out->open(file.string(), spec));
  REQUIRE(out->write_image(type, pixels));
  REQUIRE(out->close());
}
}  // namespace

TEST_CASE("readImage: 8-bit is sRGB unless tagged linear - float is linear unless tagged sRGB", "[imageio]") {
  const fs::path dir = fs::temp_directory_path() / ("lucent-cs-" + std::to_string(::getpid()));
  fs::create_directories(dir);
  const unsigned char px8[6] = {128, 128, 128, 255, 0, 255};
  const float pxf[6] = {0.5f, 0.5f, 0.5f, 1.f, 0.f, 2.f};

  writeRaw(dir / "srgb.png", 3, OIIO::TypeDesc::UINT8, px8, nullptr);
  Image a = readImage(dir / "srgb.png");
  CHECK(a.at(0, 0).x == Approx(srgbToLinear(128.f / 255.f)).epsilon(1e-6));
  CHECK(a.at(1, 0) == Color(1.f, 0.f, 1.f));

  writeRaw(dir / "linear.png", 3, OIIO::TypeDesc::UINT8, px8, "Linear");
  Image b = readImage(dir / "linear.png");
  CHECK(b.at(0, 0).x == Approx(128.f / 255.f).epsilon(1e-6));

  writeRaw(dir / "float.exr", 3, OIIO::TypeDesc::FLOAT, pxf, nullptr);
  CHECK(readImage(dir / "float.exr").at(0, 0).x == 0.5f);

  writeRaw(dir / "srgbfloat.tif", 3, OIIO::TypeDesc::FLOAT, pxf, "sRGB");
  CHECK(readImage(dir / "srgbfloat.tif").at(0, 0).x == Approx(srgbToLinear(0.5f)).epsilon(1e-6));

  const unsigned char grey[2] = {255, 0};
  writeRaw(dir / "grey.png", 1, OIIO::TypeDesc::UINT8, grey, nullptr);
  Image g = readImage(dir / "grey.png");
  CHECK(g.at(0, 0) == Color(1.f));
  CHECK(g.at(1, 0) == Color(0.f));
  fs::remove_all(dir);
}
