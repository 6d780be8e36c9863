// End to end: `lucent render --plan auto|full --stats`, the binary as a subprocess. The stats carry the
// plan with its reasons, and the two plans write the same image.
#include <catch2/catch.hpp>

#include <nlohmann/json.hpp>

#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <sstream>
#include <string>
#include <unistd.h>

#include "renderer/image/ImageIO.h"
#include "renderer/scene/Plan.h"

namespace {

namespace fs = std::filesystem;

nlohmann::json readJson(const fs::path& p) {
  std::ifstream in(p);
  std::stringstream ss;
  ss << in.rdbuf();
  return nlohmann::json::parse(ss.str());
}

int renderCli(const fs::path& scene, const fs::path& out, const fs::path& stats, const std::string& plan) {
  const std::string cmd = std::string("'") + LUCENT_CLI_PATH + "' render '" + scene.string() + "' -o '" + out.string() +
                          "' --stats '" + stats.string() + "' --plan " + plan + " --quiet --threads 2";
  const int status = std::system(cmd.c_str());
  return WIFEXITED(status) ? WEXITSTATUS(status) : -1;
}

}  // namespace

TEST_CASE("cli: --stats has the plan with reasons - --plan full gives the same image", "[plan][cli]") {
  const fs::path dir = fs::temp_directory_path() / ("lucent_plan_cli_" + std::to_string(::getpid()));
  fs::create_directories(dir);
  // One sphere, mode auto, max_depth 1: raster without shadow maps.
  {
    std::ofstream(dir / "sphere.json") << R"({
      "film": {"width": 40, "height": 30},
      "camera": {"type": "perspective", "position": [0, 2, 4], "look_at": [0, 0.5, 0], "up": [0, 1, 0], "fov_y": 45},
      "render": {"mode": "auto", "spp": 2, "max_depth": 1},
      "materials": {"white": {"type": "diffuse", "albedo": [0.7, 0.7, 0.7]}},
      "shapes": [{"type": "sphere", "center": [0, 0.5, 0], "radius": 0.6, "material": "white"}],
      "lights": [{"type": "point", "position": [2, 3, 2], "intensity": [20, 20, 20]}]})";
  }
  REQUIRE(renderCli(dir / "sphere.json", dir / "auto.exr", dir / "auto.json", "auto") == 0);
  REQUIRE(renderCli(dir / "sphere.json", dir / "full.exr", dir / "full.json", "full") == 0);
  const nlohmann::json a = readJson(dir / "auto.json"), f = readJson(dir / "full.json");
  CHECK(a["mode"] == "raster");
  CHECK(f["mode"] == "raster");
  CHECK(a["plan"]["mode_reason"].get<std::string>().rfind("raster", 0) == 0);
  bool shadowsSkipped = false;
  for (const auto& s : a["plan"]["skipped"]) {
    CHECK_FALSE(s["reason"].get<std::string>().empty());
    if (s["effect"] == "shadows") shadowsSkipped = true;
  }
  CHECK(shadowsSkipped);
  CHECK(f["plan"]["skipped"].empty());
  CHECK(f["plan"]["effects"].size() == std::size_t(lucent::Effect::kCount));
  CHECK(a["counters"]["shadow_map_passes"] == 0);
  CHECK(f["counters"]["shadow_map_passes"].get<std::uint64_t>() > 0);
  const lucent::Image ia = lucent::readImage(dir / "auto.exr"), ib = lucent::readImage(dir / "full.exr");
  REQUIRE(ia.rgb.size() == ib.rgb.size());
  CHECK(ia.rgb == ib.rgb);
  fs::remove_all(dir);
}
