// Every OBJ and glTF file of Debian's assimp-testmodels (deploy/deps.sh; the 68 of OBJ/ and glTF2/, plus
// glTF 1.0 and invalid/) submitted to a real lucentd: each submission is accepted (202) or refused as the
// user's input (4xx), never 5xx; every accepted job ends, and its status, event stream and the job list
// are JSON (warnings quoting Latin-1 names in valid UTF-8). Before, OBJ/regr01.obj and
// OBJ/box_mat_with_spaces.obj made POST /v1/jobs answer 500 (nlohmann's type_error.316).
#include <catch2/catch.hpp>
#include <nlohmann/json.hpp>

#include <algorithm>

#include "tests/server/ServerFixture.h"

using namespace lucent::test;
using nlohmann::json;
namespace fs = std::filesystem;

TEST_CASE("assimp-testmodels: every OBJ/glTF file through lucentd, no 5xx", "[server][models]") {
  const fs::path root = "/usr/share/assimp/models";
  if (!fs::is_directory(root / "OBJ")) {
    WARN("assimp-testmodels is not installed (deploy/deps.sh installs it for the full suite): skipped");
    return;
  }
  std::vector<std::string> files;
  for (const char* sub : {"OBJ", "glTF", "glTF2", "invalid"})
    for (const auto& e : fs::recursive_directory_iterator(root / sub)) {
      std::string ext = e.path().extension().string();
      std::transform(ext.begin(), ext.end(), ext.begin(), [](unsigned char c) { return char(std::tolower(c)); });
      if (e.is_regular_file() && (ext == ".obj" || ext == ".gltf" || ext == ".glb"))
        files.push_back(e.path().lexically_relative(root).generic_string());
    }
  std::sort(files.begin(), files.end());
  REQUIRE(files.size() >= 68);

  TempDir dir("models");
  Lucentd d(dir.path(), {"--assets", root.string(), "--workers", "2"});
  std::map<std::string, std::string> ids;  // file -> job id
  int refused = 0;
  for (const std::string& f : files) {
    const bool obj = fs::path(f).extension() == ".obj";
    const json doc = {{"film", {{"width", 16}, {"height", 16}}},
                      {"render", {{"spp", 1}, {"max_depth", 2}}},
                      {"camera", {{"position", {0, 0, 5}}, {"look_at", {0, 0, 0}}}},
                      {"materials", {{"m", {{"type", "diffuse"}}}}},
                      {"shapes", {{{"type", obj ? "obj" : "gltf"}, {"file", f}, {"material", "m"}}}},
                      {"lights", {{{"type", "environment"}, {"radiance", {1, 1, 1}}}}}};
    const Reply r = post(d.port(), "/v1/jobs", doc.dump());
    INFO(f << ": " << r.status << " " << r.body);
    REQUIRE(r.status > 0);
    CHECK(r.status < 500);
    const json body = json::parse(r.body, nullptr, false);
    REQUIRE(body.is_object());
    if (r.status == 202) {
      ids[f] = body["id"].get<std::string>();
    } else {
      CHECK(r.status >= 400);
      CHECK(body["error"]["pointer"].is_string());
      ++refused;
    }
  }
  // The two that answered 500 are accepted now, with their warnings.
  REQUIRE(ids.count("OBJ/regr01.obj"));
  REQUIRE(ids.count("OBJ/box_mat_with_spaces.obj"));
  for (const auto& [f, id] : ids) {
    INFO(f);
    const std::string state = waitState(
        d.port(), id, [](const std::string& s) { return s == "done" || s == "failed"; }, std::chrono::seconds(60));
    CHECK((state == "done" || state == "failed"));
    const Reply s = get(d.port(), "/v1/jobs/" + id);
    CHECK(s.status == 200);
    CHECK(json::parse(s.body, nullptr, false).is_object());  // nlohmann refuses invalid UTF-8
  }
  const json regr = json::parse(get(d.port(), "/v1/jobs/" + ids.at("OBJ/regr01.obj")).body);
  CHECK(regr.dump().find("Terraind\xEF\xBF\xBDk") != std::string::npos);  // the Latin-1 name, replaced
  for (const SseEvent& e : readEvents(d.port(), ids.at("OBJ/regr01.obj"), std::chrono::seconds(10)))
    CHECK(json::parse(e.data, nullptr, false).is_object());
  const Reply list = get(d.port(), "/v1/jobs");
  CHECK(list.status == 200);
  CHECK(json::parse(list.body, nullptr, false).is_array());
  INFO(ids.size() << " accepted, " << refused << " refused");
  CHECK(ids.size() + std::size_t(refused) == files.size());
}
