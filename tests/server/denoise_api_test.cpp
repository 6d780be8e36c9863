// render.denoise through lucentd (issue 29): the job's image is the denoised one, ?variant=raw the raw
// one (both decode, and they differ: the denoised one is smoother), a bad variant is a 400 naming
// /variant, a job that does not denoise has no denoised variant; previews stream in both variants and the
// convergence series carries the denoised estimate beside the raw one.
#include <catch2/catch.hpp>
#include <nlohmann/json.hpp>

#include <cmath>

#include "renderer/image/ImageIO.h"
#include "tests/server/ServerFixture.h"

using namespace lucent::test;
using nlohmann::json;
using namespace std::chrono_literals;

namespace {
// CONTRACT §4's relative RMSE of a against ref.
double relError(const lucent::Image& a, const lucent::Image& ref) {
  double s = 0.0;
  for (std::size_t i = 0; i < ref.rgb.size(); ++i) {
    const double d = double(a.rgb[i]) - double(ref.rgb[i]);
    s += d * d / (double(ref.rgb[i]) * double(ref.rgb[i]) + 0.01);
  }
  return std::sqrt(s / double(ref.rgb.size()));
}

std::string submitted(int port, const std::string& body) {
  Reply r = post(port, "/v1/jobs", body);
  INFO(r.body);
  REQUIRE(r.status == 202);
  return json::parse(r.body)["id"];
}
}  // namespace

TEST_CASE("render.denoise: the denoised image by default, variant=raw the raw one, previews of both", "[server][denoise]") {
  TempDir dir("denoise");
  Lucentd d(dir.path(), {"--publish-ms", "100"});
  // A 2 s time budget: several passes, so denoised previews are published before the final NFOR.
  json live = json::parse(scene(48, 32, 1 << 20, 2.0));
  live["render"]["denoise"] = true;
  const std::string liveId = submitted(d.port(), live.dump());
  int rawEvents = 0, denoisedEvents = 0;
  const auto events = readEvents(d.port(), liveId, 60s, [&](const SseEvent& e) {
    if (e.type == "image") {
      const json j = json::parse(e.data);
      const bool dn = j.value("variant", "") == "denoised";
      (dn ? denoisedEvents : rawEvents)++;
      CHECK((j["url"].get<std::string>().find("variant=denoised") != std::string::npos) == dn);
    }
    return true;
  });
  REQUIRE(!events.empty());
  REQUIRE(events.back().type == "done");
  CHECK(rawEvents >= 1);
  CHECK(denoisedEvents >= 1);

  // 16 spp, denoised, against a 1024-spp reference of the same scene.
  json sc = json::parse(scene(48, 32, 16));
  sc["render"]["denoise"] = true;
  const std::string id = submitted(d.port(), sc.dump());
  json refScene = json::parse(scene(48, 32, 1024));
  refScene["render"]["seed"] = 7;  // independent of the measured render's samples
  const std::string refId = submitted(d.port(), refScene.dump());
  for (const std::string& j : {id, refId})
    REQUIRE(waitState(d.port(), j, [](const std::string& s) { return s == "done"; }, 60000ms) == "done");

  const json st = json::parse(get(d.port(), "/v1/jobs/" + id).body);
  CHECK(st["plan"]["denoise"]["enabled"] == true);
  CHECK(st["links"]["raw"] == "/v1/jobs/" + id + "/image?format=png&variant=raw");
  REQUIRE(st["denoised_error_estimate"].is_number());
  CHECK(st["denoised_error_estimate"].get<double>() < st["error_estimate"].get<double>());
  CHECK(st["denoise"]["final"] == true);
  const json conv = json::parse(get(d.port(), "/v1/jobs/" + id + "/convergence").body);
  REQUIRE(conv.size() >= 2);
  CHECK(conv.back()["denoiser"] == "final");
  CHECK(conv.back()["denoised_error"].is_number());

  const Reply den = get(d.port(), "/v1/jobs/" + id + "/image?format=png");
  const Reply raw = get(d.port(), "/v1/jobs/" + id + "/image?format=png&variant=raw");
  const Reply explicitDen = get(d.port(), "/v1/jobs/" + id + "/image?format=png&variant=denoised");
  REQUIRE(den.status == 200);
  REQUIRE(raw.status == 200);
  CHECK(den.header("X-Lucent-Variant") == "denoised");
  CHECK(raw.header("X-Lucent-Variant") == "raw");
  CHECK(explicitDen.body == den.body);
  CHECK(isPng(den.body, 48, 32));
  CHECK(isPng(raw.body, 48, 32));
  CHECK(den.body != raw.body);
  const lucent::Image a = lucent::decodeImage(den.body), b = lucent::decodeImage(raw.body);
  REQUIRE(a.width == 48);
  REQUIRE(b.width == 48);
  const Reply refExr = get(d.port(), "/v1/jobs/" + refId + "/image?format=exr");
  REQUIRE(refExr.status == 200);
  const lucent::Image ref = lucent::decodeImage(refExr.body);
  const lucent::Image da = lucent::decodeImage(get(d.port(), "/v1/jobs/" + id + "/image?format=exr").body);
  const lucent::Image ra = lucent::decodeImage(get(d.port(), "/v1/jobs/" + id + "/image?format=exr&variant=raw").body);
  REQUIRE(da.rgb.size() == ref.rgb.size());
  REQUIRE(ra.rgb.size() == ref.rgb.size());
  const double eDenoised = relError(da, ref), eRaw = relError(ra, ref);
  INFO("raw " << eRaw << ", denoised " << eDenoised);
  CHECK(eDenoised < 0.85 * eRaw);
  const Reply exr = get(d.port(), "/v1/jobs/" + id + "/image?format=exr");
  const Reply rawExr = get(d.port(), "/v1/jobs/" + id + "/image?format=exr&variant=raw");
  CHECK(isExr(exr.body));
  CHECK(isExr(rawExr.body));
  // The raw EXR carries the layers a user's own denoiser needs; the denoised one is colour only (what
  // Blender's image loader reads: the add-on fetches it).
  CHECK(rawExr.body.find("albedo.R") != std::string::npos);
  CHECK(rawExr.body.find("normal.X") != std::string::npos);
  CHECK(exr.body.find("albedo.R") == std::string::npos);

  const Reply bad = get(d.port(), "/v1/jobs/" + id + "/image?variant=clean");
  CHECK(bad.status == 400);
  CHECK(json::parse(bad.body)["error"]["pointer"] == "/variant");

  // A job that does not denoise: its raw image only.
  const std::string pid = refId;
  CHECK(get(d.port(), "/v1/jobs/" + pid + "/image?variant=raw").status == 200);
  const Reply none = get(d.port(), "/v1/jobs/" + pid + "/image?variant=denoised");
  CHECK(none.status == 404);
  CHECK(json::parse(none.body)["error"]["code"] == "not_denoised");
  CHECK_FALSE(json::parse(get(d.port(), "/v1/jobs/" + pid).body)["links"].contains("raw"));
}
