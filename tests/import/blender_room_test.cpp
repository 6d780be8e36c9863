// A room built in Blender 3.4 and exported with its own glTF exporter (tests/data/blender/make_blender_room.py):
// Lucent renders room.glb through the file's camera, and each region's mean (walls, floor, ceiling, a rough
// gold sphere, a glossy plastic sphere, a textured box, the emissive panel) must be within 5 % of what
// Cycles renders for the same scene (room_cycles.json; regions in room_regions.pgm; the script says how
// Cycles was set up), by its luminance and each channel. Issue 28: before energy-conserving GGX and
// layering, the walls came out 11-26 % darker; with Schlick's Fresnel for the dielectric the blue plastic's
// red channel was 0.951 of Cycles at 1024 spp (its luminance 0.958), with the exact curve (Cycles'
// Principled uses it too) 0.975 (0.969). What is left of the plastic's gap is Cycles 3.4's Principled
// v1 adding its specular on top of a full diffuse: with that diffuse emulated in Lucent (an experiment,
// docs/rendering.md) the sphere is 1.006-1.009 of Cycles. Measured at 1024 spp (LUCENT_ROOM_SPP=1024;
// the test prints each region's ratios): walls 1.01-1.03, gold sphere 1.00-1.01, plastic 0.963-0.975, box
// 1.04-1.05, panel 1.00. The render is small (96 x 72, 192 spp): the regions' means average out its
// noise (about 1 % on the box's 86 pixels; at 192 spp every channel is within 4.1 %).
#include <catch2/catch.hpp>

#include <cstdio>
#include <cstdlib>
#include <fstream>
#include <nlohmann/json.hpp>
#include <sstream>

#include "tests/import/ImportTestUtil.h"

using namespace lucent;

namespace {

std::vector<std::uint8_t> readPgm(const std::filesystem::path& file, int& w, int& h) {
  std::ifstream in(file, std::ios::binary);
  std::string magic;
  int maxv = 0;
  in >> magic >> w >> h >> maxv;
  in.get();
  REQUIRE(magic == "P5");
  std::vector<std::uint8_t> px(std::size_t(w) * std::size_t(h));
  in.read(reinterpret_cast<char*>(px.data()), std::streamsize(px.size()));
  REQUIRE(in.good());
  return px;
}

}  // namespace

#if defined(LUCENT_SANITIZE)
// Under ASan+UBSan the test is there for memory and UB checks of the import and the render: fewer
// samples, and the noise of 32 spp allowed for (still far from the 11-26 % it guards against).
constexpr int kSpp = 32;
constexpr double kLuminance = 0.08, kChannel = 0.10;
#else
constexpr int kSpp = 192;
constexpr double kLuminance = 0.05, kChannel = 0.05;
#endif

TEST_CASE("blender room: every region within 5 % of Cycles (Multiscatter GGX)", "[import][blender][energy]") {
  // LUCENT_ROOM_SPP overrides the sample count for measuring (docs/rendering.md's figures are at 1024).
  int spp = kSpp;
  if (const char* e = std::getenv("LUCENT_ROOM_SPP")) spp = std::max(1, std::atoi(e));
  const auto dir = test::dataDir() / "blender";
  std::ifstream jf(dir / "room_cycles.json");
  REQUIRE(jf.good());
  const nlohmann::json ref = nlohmann::json::parse(jf);
  int w = 0, h = 0;
  const std::vector<std::uint8_t> regions = readPgm(dir / "room_regions.pgm", w, h);
  REQUIRE(w == ref["width"].get<int>());
  REQUIRE(h == ref["height"].get<int>());
  const std::string doc = R"({"film": {"width": )" + std::to_string(w) + R"(, "height": )" + std::to_string(h) +
                          R"(}, "camera": {"type": "gltf", "shape": 0},
      "render": {"spp": )" + std::to_string(spp) + R"(, "max_depth": )" + std::to_string(ref["bounces"].get<int>()) + R"(, "seed": 3},
      "shapes": [{"type": "gltf", "file": "room.glb"}]})";
  const test::Rendered r = test::renderDoc(doc, dir, "blender_room");
  for (const auto& reg : ref["regions"]) {
    const int index = reg["index"].get<int>();
    DVec3 sum(0.0);
    int n = 0;
    for (int y = 0; y < h; ++y)
      for (int x = 0; x < w; ++x)
        if (regions[std::size_t(y) * std::size_t(w) + std::size_t(x)] == index) sum += DVec3(r.at(x, y)), ++n;
    REQUIRE(n == reg["pixels"].get<int>());
    const DVec3 mean = sum / double(n);
    const DVec3 cycles(reg["mean"][0].get<double>(), reg["mean"][1].get<double>(), reg["mean"][2].get<double>());
    const double top = std::max(cycles.x, std::max(cycles.y, cycles.z));
    INFO(reg["name"].get<std::string>() << " (" << n << " pixels): Lucent " << mean.x << " " << mean.y << " " << mean.z
                                        << ", Cycles " << cycles.x << " " << cycles.y << " " << cycles.z);
    const auto lum = [](const DVec3& c) { return 0.2126 * c.x + 0.7152 * c.y + 0.0722 * c.z; };
    std::printf("%-15s Lucent / Cycles  r %.3f  g %.3f  b %.3f  luminance %.3f\n", reg["name"].get<std::string>().c_str(),
                mean.x / cycles.x, mean.y / cycles.y, mean.z / cycles.z, lum(mean) / lum(cycles));
    CHECK(std::abs(lum(mean) / lum(cycles) - 1.0) <= kLuminance);
    for (int c = 0; c < 3; ++c) {
      // Channels well below the region's largest (the blue of the gold sphere, ...) are judged against
      // a quarter of that largest, so a dim channel's noise does not decide.
      CHECK(std::abs(mean[c] - cycles[c]) <= kChannel * std::max(cycles[c], 0.25 * top));
    }
  }
}
