// memory_budget (issue 27; docs/api.md "Memory budget"): a job estimated over --max-job-memory is
// refused before anything is loaded (422 over_memory_budget, naming the estimate and the budget; the
// CLI exits 2); a texture that grew past its estimate after the submission stops at the budget while
// loading and fails its job alone with that code; the server and the next job go on.
#include <catch2/catch.hpp>
#include <nlohmann/json.hpp>

#include <sys/wait.h>

#include <cstdio>
#include <fstream>
#include <thread>

#include "renderer/core/Error.h"
#include "renderer/image/ImageIO.h"
#include "renderer/render/MemoryEstimate.h"
#include "renderer/render/Render.h"
#include "renderer/scene/SceneParser.h"
#include "renderer/shading/Texture.h"
#include "tests/server/ServerFixture.h"

using namespace lucent;
using namespace lucent::test;
using nlohmann::json;
using namespace std::chrono_literals;

namespace {

// An RGB gradient (not grey: three channels kept), w x h, as an 8-bit PNG.
void writeTexture(const std::filesystem::path& p, int w, int h) {
  Image img = Image::make(w, h);
  for (int y = 0; y < h; ++y)
    for (int x = 0; x < w; ++x) img.set(x, y, Color(float(x) / w, float(y) / h, 0.5f));
  writeImageAtomic(p, img);
}

// A 32x32 quad textured with `files` (one material each).
std::string texturedScene(const std::vector<std::string>& files, int spp = 1) {
  json materials = json::object(), shapes = json::array();
  for (std::size_t i = 0; i < files.size(); ++i) {
    const std::string m = "m" + std::to_string(i);
    materials[m] = {{"type", "diffuse"}, {"albedo", {{"file", files[i]}, {"filter", "trilinear"}}}};
    shapes.push_back({{"type", "mesh"},
                      {"positions", {-1, -1, 0, 1, -1, 0, 1, 1, 0, -1, 1, 0}},
                      {"uvs", {0, 1, 1, 1, 1, 0, 0, 0}},
                      {"indices", {0, 1, 2, 0, 2, 3}},
                      {"material", m}});
  }
  return json{{"film", {{"width", 32}, {"height", 32}}},
              {"camera", {{"type", "perspective"}, {"position", {0, 0, 3}}, {"look_at", {0, 0, 0}}, {"up", {0, 1, 0}}, {"fov_y", 50}}},
              {"render", {{"spp", spp}, {"max_depth", 2}}},
              {"materials", materials},
              {"shapes", shapes},
              {"lights", {{{"type", "point"}, {"position", {0, 0, 3}}, {"intensity", {5, 5, 5}}}}}}
      .dump();
}

}  // namespace

TEST_CASE("memory_budget: the estimate counts texels from the headers, a file grown since stops at the budget",
          "[server][memory]") {
  TempDir dir("membudget-unit");
  writeTexture(dir.path() / "t.png", 256, 128);
  ParseOptions po;
  po.base_dir = dir.path();
  const SceneDesc desc = parseScene(texturedScene({"t.png"}), po);
  const MemoryEstimate e = estimateMemory(desc);
  CHECK(e.textures == MipMap::storageBytes(256, 128, 3, MipMap::Format::Byte));
  CHECK(e.film >= 32u * 32u * 48u);
  CHECK(e.accel >= 2u * 100u);
  CHECK(e.describe().find("textures 128.0 KiB") != std::string::npos);

  // Prepared within a budget of twice the estimate: the charges stay under it.
  {
    RenderSession s(std::make_shared<const SceneDesc>(desc), 2 * e.total());
    s.film();
    CHECK(s.memoryCharged() > e.textures);
    CHECK(s.memoryCharged() <= e.total());
  }
  // The file replaced by a larger one after the estimate: loading stops at the budget.
  writeTexture(dir.path() / "t.png", 2048, 2048);
  try {
    RenderSession s(std::make_shared<const SceneDesc>(desc), 2 * e.total());
    FAIL("the grown texture was loaded past the budget");
  } catch (const SceneError& err) {
    CHECK(err.kind() == SceneError::Kind::OverMemoryBudget);
    CHECK(std::string(err.what()).find("texture t.png") != std::string::npos);
  }
}

TEST_CASE("memory_budget: a BVH past the budget is refused by Embree's memory monitor, not built", "[server][memory]") {
  // A cube subdivided 6 times: 49 152 triangles, ~6 MB of BVH at the build's peak.
  const json cube = {
      {"film", {{"width", 16}, {"height", 16}}},
      {"camera", {{"type", "perspective"}, {"position", {0, 0, 5}}, {"look_at", {0, 0, 0}}, {"up", {0, 1, 0}}, {"fov_y", 40}}},
      {"render", {{"spp", 1}}},
      {"materials", {{"w", {{"type", "diffuse"}, {"albedo", {0.5, 0.5, 0.5}}}}}},
      {"shapes",
       {{{"type", "mesh"},
         {"positions", {-1, -1, -1, 1, -1, -1, 1, 1, -1, -1, 1, -1, -1, -1, 1, 1, -1, 1, 1, 1, 1, -1, 1, 1}},
         {"indices", {0, 2, 1, 0, 3, 2, 4, 5, 6, 4, 6, 7, 0, 1, 5, 0, 5, 4, 2, 3, 7, 2, 7, 6, 1, 2, 6, 1, 6, 5, 0, 4, 7, 0, 7, 3}},
         {"material", "w"},
         {"subdivide", 6}}}},
      {"lights", {{{"type", "point"}, {"position", {0, 3, 3}}, {"intensity", {10, 10, 10}}}}}};
  auto desc = std::make_shared<const SceneDesc>(parseScene(cube.dump(), ParseOptions{}));
  CHECK(estimateMemory(*desc).accel >= 49152u * 160u);  // the estimate covers the build's peak
  try {
    RenderSession s(desc, 3u << 20);
    FAIL("a BVH past the budget was built");
  } catch (const SceneError& e) {
    CHECK(e.kind() == SceneError::Kind::OverMemoryBudget);
    CHECK(std::string(e.what()).find("the BVH of 49152 primitives") != std::string::npos);
  }
  RenderSession ok(desc, estimateMemory(*desc).total());
  CHECK(ok.accelBytes() > 3u << 20);
}

TEST_CASE("memory_budget: refused with 422 over_memory_budget before loading, a grown file fails its job alone",
          "[server][memory]") {
  TempDir dir("membudget");
  for (int i = 0; i < 4; ++i) writeTexture(dir.path() / ("t" + std::to_string(i) + ".png"), 1024, 1024);
  writeTexture(dir.path() / "small.png", 64, 64);
  // Four 1024^2 RGB textures: 4 x 4.0 MiB with mips, over a 12 MiB budget.
  Lucentd d(dir.path(), {"--assets", dir.path().string(), "--max-job-memory", "12MiB"});
  const std::string four = texturedScene({"t0.png", "t1.png", "t2.png", "t3.png"});
  for (const char* route : {"/v1/validate", "/v1/jobs"}) {
    const Reply r = post(d.port(), route, four);
    INFO(route << " " << r.body);
    REQUIRE(r.status == 422);
    const json e = json::parse(r.body)["error"];
    CHECK(e["code"] == "over_memory_budget");
    const std::string msg = e["message"];
    CHECK(msg.find("needs an estimated 18.1 MiB") != std::string::npos);  // the estimate...
    CHECK(msg.find("textures 16.0 MiB") != std::string::npos);
    CHECK(msg.find("budget of 12.0 MiB") != std::string::npos);  // ...and the budget
  }
  CHECK(json::parse(get(d.port(), "/v1/jobs").body).empty());  // nothing accepted
  const Reply probe = post(d.port(), "/v1/validate", texturedScene({"small.png"}));
  REQUIRE(probe.status == 200);
  CHECK(json::parse(probe.body)["memory_budget_bytes"] == 12u << 20);
  CHECK(json::parse(probe.body)["memory"]["textures"] == MipMap::storageBytes(64, 64, 3, MipMap::Format::Byte));

  // A job ahead keeps the worker busy while the texture of the next one grows past the budget (made
  // beforehand, renamed over the file at once).
  writeTexture(dir.path() / "grown.png", 2048, 2048);  // 16 MiB of texels
  const std::string slow = json::parse(post(d.port(), "/v1/jobs", scene(64, 64, 100000, 2.0)).body)["id"];
  const Reply sub = post(d.port(), "/v1/jobs", texturedScene({"small.png"}));
  REQUIRE(sub.status == 202);
  const std::string grown = json::parse(sub.body)["id"];
  const std::string next = json::parse(post(d.port(), "/v1/jobs", scene(16, 16, 4)).body)["id"];
  std::filesystem::rename(dir.path() / "grown.png", dir.path() / "small.png");
  REQUIRE(waitState(d.port(), grown, [](const std::string& s) { return s == "failed"; }, 30000ms) == "failed");
  const json st = json::parse(get(d.port(), "/v1/jobs/" + grown).body);
  CHECK(st["error_code"] == "over_memory_budget");
  CHECK(st["error"].get<std::string>().find("over the memory budget: texture small.png") != std::string::npos);
  CHECK(waitState(d.port(), slow, [](const std::string& s) { return s == "done"; }, 30000ms) == "done");
  CHECK(waitState(d.port(), next, [](const std::string& s) { return s == "done"; }, 30000ms) == "done");
  CHECK(get(d.port(), "/healthz").status == 200);
}

TEST_CASE("memory_budget: lucent render refuses a scene over --max-job-memory with exit 2", "[server][memory][cli]") {
  TempDir dir("membudget-cli");
  writeTexture(dir.path() / "t.png", 512, 512);
  std::ofstream(dir.path() / "scene.json") << texturedScene({"t.png"});
  const std::string out = (dir.path() / "out.png").string(), err = (dir.path() / "err.txt").string();
  const auto run = [&](const std::string& budget) {
    const std::string cmd = std::string(LUCENT_CLI_PATH) + " render " + (dir.path() / "scene.json").string() + " -o " +
                            out + " --quiet --max-job-memory " + budget + " 2> " + err;
    const int rc = std::system(cmd.c_str());
    return WIFEXITED(rc) ? WEXITSTATUS(rc) : -1;
  };
  CHECK(run("1MiB") == 2);
  std::ifstream in(err);
  std::string first;
  std::getline(in, first);
  CHECK(first.rfind("error: over the memory budget: the render needs an estimated", 0) == 0);
  CHECK(first.find("budget of 1.0 MiB") != std::string::npos);
  CHECK_FALSE(std::filesystem::exists(out));
  CHECK(run("64MiB") == 0);
  CHECK(std::filesystem::exists(out));
  CHECK(run("lots") == 2);
}
