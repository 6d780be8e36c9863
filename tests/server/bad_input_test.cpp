// Bad input table (CONTRACT §5): each answer has its status, the one envelope and, for 4xx about the
// document, the JSON pointer. Nothing is queued by any of them.
#include <catch2/catch.hpp>
#include <nlohmann/json.hpp>

#include "tests/server/ServerFixture.h"

using namespace lucent::test;
using nlohmann::json;

namespace {
std::string edit(const std::function<void(json&)>& f) {
  json j = json::parse(scene(16, 16, 4));
  f(j);
  return j.dump();
}
}  // namespace

TEST_CASE("bad input table with status envelope and pointer", "[server][bad_input]") {
  TempDir dir("bad");
  Lucentd d(dir.path(), {"--max-body", "1048576"});
  struct Case {
    const char* name;
    std::string body;
    int status;
    std::optional<std::string> pointer;  // nullopt: not checked
  };
  const std::vector<Case> cases = {
      {"malformed JSON", R"({"film": {"width": 16,)", 400, std::nullopt},
      {"not an object", "[1, 2, 3]", 422, std::string("")},
      {"unknown field", edit([](json& j) { j["colour"] = 1; }), 422, std::string("/colour")},
      {"unknown nested field", edit([](json& j) { j["film"]["widht"] = 3; }), 422, std::string("/film/widht")},
      {"wrong type", edit([](json& j) { j["film"]["width"] = "abc"; }), 422, std::string("/film/width")},
      {"missing material", edit([](json& j) { j["shapes"][0]["material"] = "nope"; }), 422,
       std::string("/shapes/0/material")},
      {"negative size", edit([](json& j) { j["shapes"][0]["radius"] = -1; }), 422, std::string("/shapes/0/radius")},
      {"negative width", edit([](json& j) { j["film"]["width"] = -4; }), 422, std::string("/film/width")},
      {"huge resolution", edit([](json& j) { j["film"] = {{"width", 100000}, {"height", 100000}}; }), 413,
       std::string("/film/width")},
      {"huge spp", edit([](json& j) { j["render"]["spp"] = 1000000000; }), 413, std::string("/render/spp")},
      {"path escaping --assets",
       edit([](json& j) { j["shapes"].push_back({{"type", "obj"}, {"file", "../../etc/passwd"}, {"material", "white"}}); }),
       422, std::string("/shapes/3/file")},
      {"absolute path",
       edit([](json& j) { j["shapes"].push_back({{"type", "obj"}, {"file", "/etc/passwd"}, {"material", "white"}}); }),
       422, std::string("/shapes/3/file")},
      {"bad priority", edit([](json& j) { j["priority"] = "high"; }), 422, std::string("/priority")},
      {"100k-deep JSON", std::string(100000, '[') + std::string(100000, ']'), 400, std::nullopt},
      {"oversize body", std::string(2 << 20, ' '), 413, std::nullopt},
  };
  for (const auto& c : cases) {
    SECTION(c.name) {
      Reply r = post(d.port(), "/v1/jobs", c.body);
      INFO(c.name << ": " << r.status << " " << r.body);
      if (c.status == 413 && c.body.size() > (1u << 20) && r.status == 0) {
        SUCCEED("server closed the connection while the oversize body was sent");
      } else {
        REQUIRE(r.status == c.status);
        json e = json::parse(r.body);
        REQUIRE(e.contains("error"));
        CHECK(e["error"]["code"].is_string());
        CHECK(!e["error"]["message"].get<std::string>().empty());
        if (c.pointer) CHECK(e["error"]["pointer"] == *c.pointer);
      }
    }
  }
  SECTION("unknown job and unknown route") {
    for (const char* path : {"/v1/jobs/0123456789abcdef", "/v1/jobs/0123456789abcdef/image",
                             "/v1/jobs/0123456789abcdef/convergence", "/v1/jobs/..%2f..%2fetc", "/v2/anything"}) {
      Reply r = get(d.port(), path);
      INFO(path);
      CHECK(r.status == 404);
      CHECK(json::parse(r.body)["error"]["code"] == "not_found");
    }
    CHECK(post(d.port(), "/v1/jobs/0123456789abcdef", "{}").status == 405);
  }
  CHECK(json::parse(get(d.port(), "/v1/jobs").body).empty());
  CHECK(dir.path().string().size() > 0);
}
