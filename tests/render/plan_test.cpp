#include <catch2/catch.hpp>

#include <algorithm>

#include "renderer/render/Render.h"
#include "tests/trace/SceneBuilders.h"

using namespace lucent;
using namespace lucent::test;

namespace {
bool skipped(const Plan& p, Effect e) {
  return std::any_of(p.skipped.begin(), p.skipped.end(), [&](const Plan::Skip& s) { return s.effect == e && !s.reason.empty(); });
}
}  // namespace

TEST_CASE("plan: obvious skips carry a reason, full enables everything", "[plan]") {
  SceneDesc s = cornellBox(16, 16, 4);
  const Plan p = plan(s, s.render);
  CHECK(p.mode == RenderMode::Path);
  for (Effect e : {Effect::Refraction, Effect::Textures, Effect::Environment, Effect::ShadowMaps, Effect::Glossy,
                   Effect::SpecularReflection}) {
    CHECK_FALSE(p.has(e));
    CHECK(skipped(p, e));
  }
  for (Effect e : {Effect::DirectLighting, Effect::Shadows, Effect::Indirect, Effect::AreaLights, Effect::Antialiasing})
    CHECK(p.has(e));
  RenderSettings full = s.render;
  full.plan = PlanMode::Full;
  const Plan f = plan(s, full);
  CHECK(f.skipped.empty());
  for (int i = 0; i < int(Effect::kCount); ++i) CHECK(f.has(Effect(i)));

  s.render.max_depth = 1;
  s.render.spp = 1;
  const Plan q = plan(s, s.render);
  CHECK(skipped(q, Effect::Indirect));
  CHECK(skipped(q, Effect::Antialiasing));
}

TEST_CASE("plan: mode auto picks raster without global effects, path otherwise, and says why", "[plan]") {
  SceneDesc s;
  addQuad(s, {-1, 0, 1}, {2, 0, 0}, {0, 0, -2}, addMaterial(s, diffuse(Color(0.5f))));
  LightDesc l;
  l.position = {0, 2, 0};
  l.intensity = Color(5.f);
  s.lights.push_back(l);
  // A ball above the floor, so that something can cast a shadow (a single planar quad cannot: the
  // planner skips shadows, and shadow maps with them, for it).
  addSphere(s, {0, 0.5f, 0}, 0.2f, 0);
  s.render.mode = RenderMode::Auto;
  s.render.max_depth = 1;
  Plan p = plan(s, s.render);
  CHECK(p.mode == RenderMode::Raster);
  CHECK_FALSE(p.mode_reason.empty());
  s.render.max_depth = 4;
  p = plan(s, s.render);
  CHECK(p.mode == RenderMode::Path);
  CHECK_FALSE(p.mode_reason.empty());
  // No light at all: nothing to light or shadow.
  s.lights.clear();
  s.render.mode = RenderMode::Path;
  p = plan(s, s.render);
  CHECK(skipped(p, Effect::DirectLighting));
  CHECK(skipped(p, Effect::Shadows));
}
