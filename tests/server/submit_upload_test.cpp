// `lucent submit` with uploads (issue 26), end to end against a lucentd whose --assets folder is empty: a
// scene with its own glTF (+ .bin + PNG) is done and its texture shows; the same submit again sends no
// blob bytes (lucent_blob_bytes_received_total unchanged); a .glb alone is one request; an "assets" map
// naming absent blobs is exit 2 with `error: /assets: ...`. Registered only in a tree with the blob store
// (server/assets), whose routes it drives.
#include <catch2/catch.hpp>
#include <nlohmann/json.hpp>

#include <cstdlib>
#include <fstream>
#include <sstream>
#include <sys/wait.h>

#include "renderer/image/ImageIO.h"
#include "tests/server/ServerFixture.h"

using namespace lucent::test;
using nlohmann::json;
namespace fs = std::filesystem;

namespace {

const fs::path kQuad = fs::path(LUCENT_TEST_DATA_DIR) / "blender" / "textured_quad_files";

std::string slurp(const fs::path& p) {
  std::ifstream in(p, std::ios::binary);
  std::ostringstream ss;
  ss << in.rdbuf();
  return ss.str();
}

// The value of a Prometheus series without labels.
double metric(int port, const std::string& name) {
  const Reply m = get(port, "/metrics");
  REQUIRE(m.status == 200);
  std::istringstream lines(m.body);
  for (std::string line; std::getline(lines, line);)
    if (line.rfind(name + " ", 0) == 0) return std::stod(line.substr(name.size() + 1));
  FAIL("no series " << name);
  return 0;
}

int run(const std::string& cmd) {
  const int rc = std::system(cmd.c_str());
  return WIFEXITED(rc) ? WEXITSTATUS(rc) : -1;
}

}  // namespace

TEST_CASE("lucent submit uploads a scene's glTF, .bin and PNG once - a .glb is one request", "[server][cli][upload]") {
  TempDir dir("upload");
  fs::create_directories(dir.path() / "empty-assets");
  Lucentd d(dir.path() / "data", {"--assets", (dir.path() / "empty-assets").string()});
  const fs::path proj = dir.path() / "project";
  fs::create_directories(proj / "models");
  for (const char* f : {"textured_quad.gltf", "textured_quad.bin", "quadrants.png"}) fs::copy_file(kQuad / f, proj / "models" / f);
  // Seen from above, the quad fills the film with its four quadrants (red, green / blue, white).
  std::ofstream(proj / "scene.json") << R"({
    "film": {"width": 32, "height": 32},
    "camera": {"type": "orthographic", "position": [0, 5, 0], "look_at": [0, 0, 0], "up": [0, 0, -1], "height": 2},
    "render": {"mode": "path", "spp": 16, "max_depth": 2},
    "shapes": [{"type": "gltf", "file": "models/textured_quad.gltf"}],
    "lights": [{"type": "environment", "radiance": [1, 1, 1]}]})";
  const std::string cli = std::string(LUCENT_CLI_PATH);
  const fs::path out = dir.path() / "out.png", err = dir.path() / "err.txt";
  const double before = metric(d.port(), "lucent_blob_bytes_received_total");
  REQUIRE(run(cli + " submit " + (proj / "scene.json").string() + " --server " + d.url() + " --watch -o " +
              out.string() + " > /dev/null 2> " + err.string()) == 0);
  INFO(slurp(err));
  const double first = metric(d.port(), "lucent_blob_bytes_received_total");
  const double bytes = double(fs::file_size(proj / "models" / "textured_quad.gltf") +
                              fs::file_size(proj / "models" / "textured_quad.bin") +
                              fs::file_size(proj / "models" / "quadrants.png"));
  CHECK(first - before == bytes);
  CHECK(slurp(err).find("3 files, 2.1 KiB: 3 uploaded (2.1 KiB), 0 already on the server") != std::string::npos);
  const lucent::Image img = lucent::decodeImage(slurp(out));
  REQUIRE(img.width == 32);
  const lucent::Color red = img.at(8, 8), green = img.at(24, 8), blue = img.at(8, 24), white = img.at(24, 24);
  INFO("red " << red.x << " " << red.y << " " << red.z << " white " << white.x << " " << white.y << " " << white.z);
  CHECK(red.x > 4 * red.y);
  CHECK(green.y > 4 * green.x);
  CHECK(blue.z > 4 * blue.x);
  CHECK(white.y > 0.8f * white.x);

  // The same submit again: every blob is on the server, none is sent.
  REQUIRE(run(cli + " submit " + (proj / "scene.json").string() + " --server " + d.url() + " > /dev/null 2> " +
              err.string()) == 0);
  CHECK(metric(d.port(), "lucent_blob_bytes_received_total") == first);
  CHECK(slurp(err).find(": 0 uploaded (0 B), 3 already on the server") != std::string::npos);

  // A .glb alone: one request, the query from the flags.
  const fs::path id = dir.path() / "id.txt";
  REQUIRE(run(cli + " submit " + (fs::path(LUCENT_TEST_DATA_DIR) / "blender" / "textured_quad.glb").string() +
              " --server " + d.url() + " --width 24 --height 16 --spp 4 > " + id.string()) == 0);
  std::string job = slurp(id);
  while (!job.empty() && job.back() == '\n') job.pop_back();
  CHECK(waitState(d.port(), job, [](const std::string& s) { return s == "done" || s == "failed"; },
                  std::chrono::seconds(60)) == "done");
  const json status = json::parse(get(d.port(), "/v1/jobs/" + job).body);
  CHECK(status["film"]["width"] == 24);

  // A manifest given by the user that names a blob the server does not have: exit 2 at /assets.
  std::ofstream(proj / "named.json") << R"({"assets": {"models/x.glb": "sha256:)" + std::string(64, 'e') +
                                            R"("}, "shapes": [{"type": "gltf", "file": "models/x.glb"}]})";
  CHECK(run(cli + " submit " + (proj / "named.json").string() + " --server " + d.url() + " 2> " + err.string()) == 2);
  CHECK(slurp(err).rfind("error: /assets: ", 0) == 0);
  CHECK(slurp(err).find("models/x.glb") != std::string::npos);
  // A file the scene names that is not in its folder: exit 2 at its pointer, before any upload.
  std::ofstream(proj / "gone.json") << R"({"shapes": [{"type": "gltf", "file": "models/gone.gltf"}]})";
  CHECK(run(cli + " submit " + (proj / "gone.json").string() + " --server " + d.url() + " 2> " + err.string()) == 2);
  CHECK(slurp(err).rfind("error: /shapes/0/file: ", 0) == 0);
}
