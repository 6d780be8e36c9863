// `lucent render` end to end: CONTRACT §4 exit codes, the first stderr line of an error, --stats.
#include <catch2/catch.hpp>

#include <nlohmann/json.hpp>
#include <sys/wait.h>
#include <unistd.h>

#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <sstream>
#include <string>

namespace fs = std::filesystem;

namespace {

struct Run {
  int code;
  std::string err;
  std::string firstLine() const { return err.substr(0, err.find('\n')); }
};

class TempDir {
public:
  TempDir() {
    std::string tmpl = (fs::temp_directory_path() / "lucent-cli-XXXXXX").string();
    path_ = mkdtemp(tmpl.data());
  }
  ~TempDir() { fs::remove_all(path_); }
  const fs::path& path() const { return path_; }

private:
  fs::path path_;
};

std::string quote(const std::string& s) { return "'" + s + "'"; }

Run lucent(const std::string& args, const fs::path& dir) {
  const fs::path errFile = dir / "stderr.txt";
  const std::string cmd = std::string(LUCENT_CLI_PATH) + " " + args + " 2>" + quote(errFile.string()) + " >/dev/null";
  const int status = std::system(cmd.c_str());
  std::ifstream in(errFile);
  std::stringstream ss;
  ss << in.rdbuf();
  return {WIFEXITED(status) ? WEXITSTATUS(status) : -1, ss.str()};
}

nlohmann::json validScene() {
  return nlohmann::json::parse(R"({
    "film": {"width": 24, "height": 16},
    "camera": {"type": "perspective", "position": [0, 1, 4], "look_at": [0, 1, 0], "up": [0, 1, 0], "fov_y": 40},
    "render": {"mode": "path", "spp": 4, "max_depth": 3, "seed": 1},
    "materials": {"white": {"type": "diffuse", "albedo": [0.8, 0.8, 0.8]},
                  "lamp": {"type": "diffuse", "albedo": [0, 0, 0], "emission": [5, 5, 5]}},
    "shapes": [{"type": "mesh", "positions": [-2, 0, 2, 2, 0, 2, 2, 0, -2, -2, 0, -2], "indices": [0, 1, 2, 0, 2, 3],
                "material": "white"},
               {"type": "sphere", "center": [0, 1, 0], "radius": 0.5, "material": "lamp"}],
    "lights": [{"type": "point", "position": [0, 3, 0], "intensity": [5, 5, 5]}]
  })");
}

fs::path writeScene(const fs::path& dir, const nlohmann::json& scene, const std::string& name = "scene.json") {
  const fs::path p = dir / name;
  std::ofstream(p) << scene.dump();
  return p;
}

}  // namespace

TEST_CASE("lucent render writes the image and the --stats schema", "[cli]") {
  TempDir dir;
  const fs::path scene = writeScene(dir.path(), validScene());
  const fs::path out = dir.path() / "out.png", stats = dir.path() / "stats.json";
  const Run r = lucent("render " + quote(scene.string()) + " -o " + quote(out.string()) + " --spp 6 --threads 2 --stats " +
                           quote(stats.string()) + " --quiet",
                       dir.path());
  INFO(r.err);
  REQUIRE(r.code == 0);
  CHECK(fs::file_size(out) > 0);
  std::ifstream in(stats);
  const nlohmann::json j = nlohmann::json::parse(in);
  CHECK(j.at("mode") == "path");
  CHECK(j.at("spp") == 6);
  CHECK(j.at("seconds").get<double>() > 0);
  CHECK(j.at("setup_seconds").get<double>() > 0);
  REQUIRE(j.at("passes").size() >= 3);
  CHECK(j.at("passes").back().at("spp") == 6);
  CHECK(j.at("plan").at("effects").is_array());
  CHECK(j.at("plan").at("skipped").is_array());
  for (const char* c : {"camera_rays", "shadow_rays", "nan_samples", "fragments", "texture_samples", "shadow_map_passes"})
    CHECK(j.at("counters").contains(c));
  CHECK(j.at("counters").at("camera_rays") == 6 * 24 * 16);
  CHECK(j.at("counters").at("nan_samples") == 0);
}

TEST_CASE("lucent render: --mode whitted and --plan full are honoured, EXR output", "[cli]") {
  TempDir dir;
  const fs::path scene = writeScene(dir.path(), validScene());
  const fs::path out = dir.path() / "out.exr", stats = dir.path() / "stats.json";
  const Run r = lucent("render " + quote(scene.string()) + " -o " + quote(out.string()) +
                           " --mode whitted --plan full --spp 2 --stats " + quote(stats.string()) + " --quiet",
                       dir.path());
  INFO(r.err);
  REQUIRE(r.code == 0);
  std::ifstream in(stats);
  const nlohmann::json j = nlohmann::json::parse(in);
  CHECK(j.at("mode") == "whitted");
  CHECK(j.at("plan").at("skipped").empty());
  CHECK(fs::file_size(out) > 0);
}

TEST_CASE("lucent render: invalid input exits 2 with `error: <pointer>: message` first on stderr", "[cli]") {
  TempDir dir;
  struct Case {
    std::string name;
    nlohmann::json scene;
    std::string extraArgs;
    std::string pointer;
  };
  std::vector<Case> cases;
  {
    auto s = validScene();
    s["shapes"][1]["radius"] = -1;
    cases.push_back({"negative radius", s, "", "/shapes/1/radius"});
  }
  {
    auto s = validScene();
    s["render"]["bogus"] = 1;
    cases.push_back({"unknown field", s, "", "/render/bogus"});
  }
  {
    auto s = validScene();
    s["shapes"][0]["material"] = "nope";
    cases.push_back({"missing material", s, "", "/shapes/0/material"});
  }
  cases.push_back({"bad --mode", validScene(), "--mode fancy", "/render/mode"});
  cases.push_back({"bad --spp", validScene(), "--spp 0", "/render/spp"});
  cases.push_back({"bad --threads", validScene(), "--threads -3", "/render/threads"});
  for (const Case& c : cases) {
    const fs::path scene = writeScene(dir.path(), c.scene);
    const Run r = lucent("render " + quote(scene.string()) + " -o " + quote((dir.path() / "x.png").string()) + " --quiet " +
                             c.extraArgs,
                         dir.path());
    INFO(c.name << ": " << r.err);
    CHECK(r.code == 2);
    CHECK(r.firstLine().rfind("error: " + c.pointer + ": ", 0) == 0);
    CHECK_FALSE(fs::exists(dir.path() / "x.png"));
  }
  // Not JSON at all, and a missing file: still exit 2 (invalid input), never a crash.
  std::ofstream(dir.path() / "broken.json") << "{\"film\": ";
  Run r = lucent("render " + quote((dir.path() / "broken.json").string()) + " -o x.png --quiet", dir.path());
  CHECK(r.code == 2);
  CHECK(r.firstLine().rfind("error: ", 0) == 0);
  r = lucent("render " + quote((dir.path() / "scene.json").string()) + " -o " + quote((dir.path() / "x.bmpx").string()) +
                 " --quiet",
             dir.path());
  CHECK(r.code == 2);
}

TEST_CASE("lucent: an error about the whole input has no pointer and reads `error: message`", "[cli]") {
  TempDir dir;
  const fs::path missing = dir.path() / "x.json";
  Run r = lucent("render " + quote(missing.string()) + " -o " + quote((dir.path() / "x.png").string()) + " --quiet",
                 dir.path());
  INFO(r.err);
  CHECK(r.code == 2);
  CHECK(r.firstLine() == "error: cannot open scene file '" + missing.string() + "'");
  // Not JSON: the message is about the document as a whole, so no `: ` pointer slot either.
  std::ofstream(dir.path() / "broken.json") << "{\"film\": ";
  r = lucent("render " + quote((dir.path() / "broken.json").string()) + " -o x.png --quiet", dir.path());
  CHECK(r.code == 2);
  CHECK(r.firstLine().rfind("error: malformed JSON", 0) == 0);
  // The remote commands print the same way: a scene file that cannot be read.
  r = lucent("submit " + quote(missing.string()) + " --server http://127.0.0.1:1", dir.path());
  CHECK(r.code == 2);
  CHECK(r.firstLine() == "error: cannot read " + missing.string());
  // A value's error still names its pointer.
  auto s = validScene();
  s["film"]["width"] = 0;
  r = lucent("render " + quote(writeScene(dir.path(), s).string()) + " -o x.png --quiet", dir.path());
  CHECK(r.code == 2);
  CHECK(r.firstLine().rfind("error: /film/width: ", 0) == 0);
}
