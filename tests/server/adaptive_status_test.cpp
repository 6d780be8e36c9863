// Adaptive sampling through the embedded queue (issue 29 part 2): the status carries the mean spp and the
// share of pixels converged (progress and the "adaptive" object), each convergence entry too, and a
// finished job whose pixels mostly stopped early says so.
#include <catch2/catch.hpp>
#include <nlohmann/json.hpp>

#include "tests/server/ServerFixture.h"

using namespace lucent::test;
using nlohmann::json;
using namespace std::chrono_literals;

TEST_CASE("adaptive job: status and convergence carry mean spp and the converged share", "[server][adaptive]") {
  TempDir dir("adaptive");
  Lucentd d(dir.path());
  // The upper part of the frame sees the black sky: no noise, converged at the first test (16 spp).
  json body = json::parse(scene(32, 24, 256));
  body["render"]["adaptive"] = {{"threshold", 0.05}, {"min_spp", 16}};
  Reply r = post(d.port(), "/v1/jobs", body.dump());
  INFO(r.body);
  REQUIRE(r.status == 202);
  const std::string id = json::parse(r.body)["id"];
  REQUIRE(waitState(d.port(), id, [](const std::string& s) { return s == "done" || s == "failed"; }, 60s) == "done");

  const json s = json::parse(get(d.port(), "/v1/jobs/" + id).body);
  INFO(s.dump());
  const json& p = s["progress"];
  REQUIRE(p["mean_spp"].is_number());
  REQUIRE(p["converged"].is_number());
  const double mean = p["mean_spp"], converged = p["converged"];
  CHECK(mean >= 16);
  CHECK(mean < 256);        // the sky stopped at 16: the mean is well under the limit
  CHECK(converged > 0.2);
  CHECK(converged <= 1.0);
  CHECK(p["spp"].get<double>() >= mean);  // spp: the most any pixel holds
  CHECK(s["adaptive"]["threshold"] == 0.05);
  CHECK(s["adaptive"]["min_spp"] == 16);
  CHECK(s["adaptive"]["mean_spp"].get<double>() == Approx(mean));

  const json conv = json::parse(get(d.port(), "/v1/jobs/" + id + "/convergence").body);
  REQUIRE(conv.is_array());
  REQUIRE(!conv.empty());
  for (const json& e : conv) CHECK(e.contains("mean_spp"));
  CHECK(conv.back()["converged"].get<double>() == Approx(converged));

  // Bad input names its pointer.
  body["render"]["adaptive"] = {{"threshold", -1}};
  Reply bad = post(d.port(), "/v1/jobs", body.dump());
  CHECK(bad.status == 422);
  CHECK(bad.body.find("/render/adaptive/threshold") != std::string::npos);
}
