// mode auto (raster without global effects, path otherwise, with the reason) and the plan as written
// to --stats and the job status.
#include <catch2/catch.hpp>

#include <nlohmann/json.hpp>

#include "renderer/render/ReportJson.h"
#include "tests/plan/PlanHarness.h"

using namespace lucent;
using namespace lucent::test;

namespace {
// Two shapes (so shadows matter) under a point light, mode auto, max_depth 1.
SceneDesc localScene() {
  SceneDesc s = stage(32, 24, 2, RenderMode::Auto, 1);
  addSphere(s, {0, 0.5f, 0}, 0.5f, addMaterial(s, phong(Color(0.6f), Color(0.2f))));
  addQuad(s, {-3, 0, 3}, {6, 0, 0}, {0, 0, -6}, addMaterial(s, diffuse(Color(0.5f))));
  s.lights.push_back(pointLight({2, 3, 2}, Color(20.f)));
  return s;
}
bool contains(const std::string& s, const std::string& part) { return s.find(part) != std::string::npos; }
}  // namespace

TEST_CASE("mode auto: raster for local lighting, path for every global effect, with the reason", "[plan][mode]") {
  SceneDesc s = localScene();
  Plan p = plan(s, s.render);
  CHECK(p.mode == RenderMode::Raster);
  CHECK(contains(p.mode_reason, "raster"));
  CHECK(p.has(Effect::ShadowMaps));
  // The render itself runs the rasterizer.
  const Run r = renderWith(s, PlanMode::Auto);
  CHECK(r.mode == RenderMode::Raster);
  CHECK(r.counters[Counters::fragments] > 0);
  CHECK(r.counters[Counters::shadow_map_passes] > 0);

  SECTION("indirect light") {
    s.render.max_depth = 4;
    p = plan(s, s.render);
    CHECK(p.mode == RenderMode::Path);
    CHECK(contains(p.mode_reason, "indirect"));
    // ... unless nothing reflects: a black scene has no indirect light at any depth.
    for (MaterialDesc& m : s.materials) m = diffuse(Color(0.f), Color(1.f));
    CHECK(plan(s, s.render).mode == RenderMode::Raster);
  }
  SECTION("refraction") {
    s.materials[0] = dielectric();
    p = plan(s, s.render);
    CHECK(p.mode == RenderMode::Path);
    CHECK(contains(p.mode_reason, "refract"));
  }
  SECTION("mirror reflection") {
    s.materials[0] = mirror(Color(0.9f));
    p = plan(s, s.render);
    CHECK(p.mode == RenderMode::Path);
    CHECK(contains(p.mode_reason, "specular"));
  }
  SECTION("area-light soft shadows; not when nothing can be shadowed") {
    s.materials[1].emission = Color(1.f);
    p = plan(s, s.render);
    CHECK(p.mode == RenderMode::Path);
    CHECK(contains(p.mode_reason, "area light"));
    SceneDesc one = s;
    one.shapes.pop_back();            // only the sphere remains ...
    one.materials[0].emission = Color(2.f);  // ... and it glows: nothing it could shadow
    CHECK(plan(one, one.render).mode == RenderMode::Raster);
  }
  SECTION("an occludable environment") {
    s.lights.push_back(environmentLight(Color(0.3f)));
    p = plan(s, s.render);
    CHECK(p.mode == RenderMode::Path);
    CHECK(contains(p.mode_reason, "environment"));
  }
  SECTION("explicit modes are kept, with no mode reason") {
    s.render.mode = RenderMode::Whitted;
    p = plan(s, s.render);
    CHECK(p.mode == RenderMode::Whitted);
    CHECK(p.mode_reason.empty());
    CHECK(skippedWithReason(p, Effect::Indirect));
  }
  SECTION("--plan full renders the mode auto chose") {
    RenderSettings full = s.render;
    full.plan = PlanMode::Full;
    CHECK(plan(s, full).mode == RenderMode::Raster);
    s.render.max_depth = 4;
    full.max_depth = 4;
    CHECK(plan(s, full).mode == RenderMode::Path);
  }
}

TEST_CASE("the plan in --stats and the job status: effects, skipped with reasons, mode_reason", "[plan][json]") {
  SceneDesc s = localScene();
  RenderSession session(std::make_shared<const SceneDesc>(s));
  const RenderReport report = render(session, {}, StopToken{});
  const nlohmann::json j = reportToJson(report);
  REQUIRE(j.contains("plan"));
  const nlohmann::json& p = j["plan"];
  REQUIRE(p["effects"].is_array());
  REQUIRE(p["skipped"].is_array());
  CHECK(p["mode_reason"].get<std::string>() == report.plan.mode_reason);
  CHECK(j["mode"] == "raster");
  // Every CONTRACT §4 name appears exactly once, in effects or in skipped (with a non-empty reason).
  std::vector<std::string> names;
  for (const auto& e : p["effects"]) names.push_back(e.get<std::string>());
  for (const auto& k : p["skipped"]) {
    REQUIRE(k.contains("effect"));
    REQUIRE(k.contains("reason"));
    CHECK_FALSE(k["reason"].get<std::string>().empty());
    names.push_back(k["effect"].get<std::string>());
  }
  std::sort(names.begin(), names.end());
  std::vector<std::string> expected = {"direct_lighting", "shadows",      "indirect",    "specular_reflection",
                                       "refraction",      "glossy",       "textures",    "environment",
                                       "area_lights",     "antialiasing", "shadow_maps", "soft_shadows",
                                       "alpha_test",      "clearcoat"};
  std::sort(expected.begin(), expected.end());
  CHECK(names == expected);
  // The counters sit next to it.
  CHECK(j["counters"]["shadow_map_passes"].get<std::uint64_t>() > 0);
  CHECK(j["counters"].contains("texture_samples"));
  // An explicit mode has no mode_reason key.
  s.render.mode = RenderMode::Path;
  CHECK_FALSE(planToJson(plan(s, s.render)).contains("mode_reason"));
}

TEST_CASE("the session computes the plan once, as plan() does, and reports it", "[plan]") {
  SceneDesc s = localScene();
  s.render.mode = RenderMode::Path;
  s.render.max_depth = 3;
  const Plan expected = plan(s, s.render);
  RenderSession session(std::make_shared<const SceneDesc>(s));
  CHECK(session.plan().effects() == expected.effects());
  REQUIRE(session.plan().skipped.size() == expected.skipped.size());
  for (std::size_t i = 0; i < expected.skipped.size(); ++i) {
    CHECK(session.plan().skipped[i].effect == expected.skipped[i].effect);
    CHECK(session.plan().skipped[i].reason == expected.skipped[i].reason);
  }
  const RenderReport r = render(session, {}, StopToken{});
  CHECK(r.plan.effects() == expected.effects());
  CHECK(r.mode == RenderMode::Path);
}
