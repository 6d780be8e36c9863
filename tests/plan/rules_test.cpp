// Each skip rule of the planner on a scene where it fires: --plan auto gives the image of --plan full
// (bitwise: every kernel draws the same sample dimensions under both plans) and the counters show that
// the skipped work was not done. And scenes where a rule must not fire, because it would change the image.
#include <catch2/catch.hpp>

#include "tests/plan/PlanHarness.h"

using namespace lucent;
using namespace lucent::test;

namespace {

// A white sphere at (0, 0.5, 0) under a point light.
SceneDesc oneSphere(RenderMode mode, int maxDepth = 4) {
  SceneDesc s = stage(48, 36, 4, mode, maxDepth);
  addSphere(s, {0, 0.5f, 0}, 0.6f, addMaterial(s, diffuse(Color(0.7f))));
  s.lights.push_back(pointLight({2, 3, 2}, Color(20.f)));
  return s;
}

// The sphere on a floor: the sphere shadows the floor.
SceneDesc sphereOnFloor(RenderMode mode, int maxDepth = 4) {
  SceneDesc s = oneSphere(mode, maxDepth);
  addQuad(s, {-3, -0.1f, 3}, {6, 0, 0}, {0, 0, -6}, addMaterial(s, diffuse(Color(0.5f))));
  return s;
}

}  // namespace

TEST_CASE("shadows: one sphere seen from outside casts no shadow ray (path, whitted)", "[plan][shadows]") {
  for (RenderMode mode : {RenderMode::Path, RenderMode::Whitted}) {
    CAPTURE(int(mode));
    SceneDesc s = oneSphere(mode);
    s.lights.push_back(environmentLight(Color(0.2f, 0.3f, 0.4f)));
    const Run a = renderWith(s, PlanMode::Auto), f = renderWith(s, PlanMode::Full);
    CHECK(skippedWithReason(a.plan, Effect::Shadows));
    CHECK(skippedWithReason(a.plan, Effect::SoftShadows));
    CHECK(f.plan.has(Effect::Shadows));
    CHECK(a.counters[Counters::shadow_rays] == 0);
    CHECK(f.counters[Counters::shadow_rays] > 0);
    CHECK(differingPixels(a.film, f.film) == 0);
    CHECK(meanValue(a.film) > 0.01);
  }
}

TEST_CASE("shadows: one sphere, noisy path (environment, 8 bounces): auto and full agree by z-test", "[plan][shadows]") {
  SceneDesc s = oneSphere(RenderMode::Path, 8);
  s.render.spp = 32;
  // Independent samples: the per-pixel sample variance is then an honest variance of the mean (with
  // Sobol points it overestimates it and z^2 would average well below 1).
  s.render.sampler = SamplerType::Independent;
  s.lights.push_back(environmentLight(Color(0.5f, 0.6f, 0.7f)));
  SceneDesc other = s;
  other.render.seed = 12345;  // independent samples: the comparison is statistical
  const Run a = renderWith(s, PlanMode::Auto), f = renderWith(other, PlanMode::Full);
  CHECK(a.counters[Counters::shadow_rays] == 0);
  CHECK(f.counters[Counters::shadow_rays] > 0);
  const ZTest t = zTest(a.film, f.film);
  CAPTURE(t.outlierFraction, t.meanZ2, t.exactMismatches);
  CHECK(t.exactMismatches == 0);
  CHECK(t.outlierFraction < 2e-3);
  CHECK(t.meanZ2 < 1.3);
  CHECK(t.meanZ2 > 0.7);
}

TEST_CASE("shadows: one sphere in raster: no shadow map is rendered", "[plan][shadows][raster]") {
  SceneDesc s = oneSphere(RenderMode::Raster, 1);
  const Run a = renderWith(s, PlanMode::Auto), f = renderWith(s, PlanMode::Full);
  CHECK(skippedWithReason(a.plan, Effect::Shadows));
  CHECK(skippedWithReason(a.plan, Effect::ShadowMaps));
  CHECK(a.counters[Counters::shadow_map_passes] == 0);
  CHECK(a.counters[Counters::shadow_map_lookups] == 0);
  CHECK(f.counters[Counters::shadow_map_passes] > 0);
  CHECK(differingPixels(a.film, f.film) == 0);
}

TEST_CASE("shadows: one planar mesh (tilted grid) casts no shadow (path, raster)", "[plan][shadows]") {
  for (RenderMode mode : {RenderMode::Path, RenderMode::Raster}) {
    CAPTURE(int(mode));
    SceneDesc s = stage(48, 36, 4, mode, mode == RenderMode::Raster ? 1 : 4);
    addTiltedGrid(s, 8, 4.f, addMaterial(s, diffuse(Color(0.6f))));
    s.lights.push_back(pointLight({1, 2, 1}, Color(10.f)));
    const Run a = renderWith(s, PlanMode::Auto), f = renderWith(s, PlanMode::Full);
    CHECK(skippedWithReason(a.plan, Effect::Shadows));
    CHECK(a.counters[Counters::shadow_rays] == 0);
    CHECK(a.counters[Counters::shadow_map_passes] == 0);
    if (mode == RenderMode::Raster)
      CHECK(f.counters[Counters::shadow_map_passes] > 0);
    else
      CHECK(f.counters[Counters::shadow_rays] > 0);
    CHECK(differingPixels(a.film, f.film) == 0);
    CHECK(meanValue(a.film) > 0.01);
  }
}

TEST_CASE("shadows: every light with shadows: false and no emitter", "[plan][shadows]") {
  for (RenderMode mode : {RenderMode::Path, RenderMode::Raster}) {
    CAPTURE(int(mode));
    SceneDesc s = sphereOnFloor(mode, mode == RenderMode::Raster ? 1 : 3);
    s.lights[0].shadows = false;
    const Run a = renderWith(s, PlanMode::Auto), f = renderWith(s, PlanMode::Full);
    CHECK(skippedWithReason(a.plan, Effect::Shadows));
    CHECK(a.counters[Counters::shadow_rays] == 0);
    CHECK(a.counters[Counters::shadow_map_passes] == 0);
    // Under full the kernels honour the light's own flag: the image is the same, shadowless.
    CHECK(differingPixels(a.film, f.film) == 0);
  }
}

TEST_CASE("shadows are kept where they show: two shapes, camera inside the sphere, non-planar mesh", "[plan][shadows]") {
  SECTION("a sphere on a floor") {
    SceneDesc s = sphereOnFloor(RenderMode::Path);
    const Run a = renderWith(s, PlanMode::Auto);
    CHECK(a.plan.has(Effect::Shadows));
    CHECK(a.counters[Counters::shadow_rays] > 0);
  }
  SECTION("two spheres") {
    SceneDesc s = oneSphere(RenderMode::Path);
    addSphere(s, {1.2f, 0.5f, 0}, 0.4f, 0);
    CHECK(plan(s, s.render).has(Effect::Shadows));
  }
  SECTION("the camera inside the sphere sees its inside, which a light outside does not reach") {
    SceneDesc s = oneSphere(RenderMode::Path);
    s.camera.position = {0, 0.5f, 0.3f};
    s.camera.look_at = {0, 0.5f, -1};
    CHECK(plan(s, s.render).has(Effect::Shadows));
    // An orthographic view rectangle that cuts the sphere is inside it too.
    s.camera.type = CameraType::Orthographic;
    s.camera.position = {0, 0.5f, 1.f};
    s.camera.height = 2.f;
    CHECK(plan(s, s.render).has(Effect::Shadows));
  }
  SECTION("one non-planar mesh (a box) shadows itself; a grid bent by 1e-3 too") {
    SceneDesc s = stage();
    addBox(s, 0, 0, {1, 1, 1}, 10.f, addMaterial(s, diffuse(Color(0.5f))));
    s.lights.push_back(pointLight({1, 3, 1}, Color(10.f)));
    CHECK(plan(s, s.render).has(Effect::Shadows));
    SceneDesc g = stage();
    addTiltedGrid(g, 4, 4.f, addMaterial(g, diffuse(Color(0.5f))));
    g.shapes[0].mesh.positions[12].y += 4e-3f;
    g.lights.push_back(pointLight({1, 3, 1}, Color(10.f)));
    CHECK(plan(g, g.render).has(Effect::Shadows));
    g.shapes[0].mesh.positions[12].y -= 4e-3f;
    CHECK_FALSE(plan(g, g.render).has(Effect::Shadows));
  }
  SECTION("an emitter casts shadows whatever the lights say") {
    SceneDesc s = sphereOnFloor(RenderMode::Path);
    s.lights[0].shadows = false;
    s.materials[0].emission = Color(1.f);
    CHECK(plan(s, s.render).has(Effect::Shadows));
  }
}

TEST_CASE("refraction and specular reflection: none without glass or mirrors - kept with them", "[plan][specular]") {
  SceneDesc s = sphereOnFloor(RenderMode::Path, 6);
  s.materials[0] = microfacet(Color(0.7f), 0.4f);  // glossy, not specular
  const Run a = renderWith(s, PlanMode::Auto), f = renderWith(s, PlanMode::Full);
  CHECK(skippedWithReason(a.plan, Effect::Refraction));
  CHECK(skippedWithReason(a.plan, Effect::SpecularReflection));
  CHECK(a.plan.has(Effect::Glossy));
  CHECK(a.counters[Counters::refraction_events] == 0);
  CHECK(a.counters[Counters::specular_events] == 0);
  CHECK(a.counters[Counters::glossy_events] > 0);
  CHECK(differingPixels(a.film, f.film) == 0);

  SceneDesc glass = s;
  glass.materials[0] = dielectric();
  const Run g = renderWith(glass, PlanMode::Auto);
  CHECK(g.plan.has(Effect::Refraction));
  CHECK(g.plan.has(Effect::SpecularReflection));
  CHECK(g.counters[Counters::refraction_events] > 0);

  SceneDesc chrome = s;
  chrome.materials[0] = mirror(Color(0.9f));
  const Run m = renderWith(chrome, PlanMode::Auto);
  CHECK(m.plan.has(Effect::SpecularReflection));
  CHECK_FALSE(m.plan.has(Effect::Refraction));
  CHECK(m.counters[Counters::specular_events] > 0);
  CHECK(m.counters[Counters::refraction_events] == 0);

  // A smooth (roughness 0) microfacet is a specular reflector, not a glossy one.
  SceneDesc smooth = s;
  smooth.materials[0] = microfacet(Color(0.9f), 0.f, 1.f);
  const Plan sp = plan(smooth, smooth.render);
  CHECK(sp.has(Effect::SpecularReflection));
  CHECK_FALSE(sp.has(Effect::Glossy));
}

// Issue 28's lobes: a scene without a clear coat or transmission builds no coat or glass lobe (the plan
// says so, the counters show no sample of them); with them, both are sampled and counted.
TEST_CASE("clearcoat and transmission: skipped without them, counted with them", "[plan][glossy]") {
  SceneDesc s = sphereOnFloor(RenderMode::Path, 6);
  s.materials[0] = microfacet(Color(0.7f), 0.4f, 0.3f);
  const Run a = renderWith(s, PlanMode::Auto), f = renderWith(s, PlanMode::Full);
  CHECK(skippedWithReason(a.plan, Effect::Clearcoat));
  CHECK(skippedWithReason(a.plan, Effect::Refraction));
  CHECK(a.counters[Counters::clearcoat_events] == 0);
  CHECK(a.counters[Counters::refraction_events] == 0);
  CHECK(a.counters[Counters::glossy_events] > 0);
  CHECK(differingPixels(a.film, f.film) == 0);

  SceneDesc coated = s;
  coated.materials[0].clearcoat = 1.f;
  coated.materials[0].clearcoat_roughness = 0.1f;
  const Run c = renderWith(coated, PlanMode::Auto);
  CHECK(c.plan.has(Effect::Clearcoat));
  CHECK(c.counters[Counters::clearcoat_events] > 0);
  coated.materials[0].clearcoat_roughness = 0.f;  // a smooth coat: a specular reflection
  CHECK(plan(coated, coated.render).has(Effect::SpecularReflection));

  SceneDesc glass = s;
  glass.materials[0].metallic = 0.f;
  glass.materials[0].transmission = 1.f;
  const Run g = renderWith(glass, PlanMode::Auto);
  CHECK(g.plan.has(Effect::Refraction));
  CHECK_FALSE(g.plan.has(Effect::Clearcoat));
  CHECK(g.counters[Counters::refraction_events] > 0);
  CHECK(g.counters[Counters::clearcoat_events] == 0);
  glass.materials[0].metallic = 1.f;  // a full metal transmits nothing
  CHECK_FALSE(plan(glass, glass.render).has(Effect::Refraction));
}

TEST_CASE("glossy: none without phong highlights or rough microfacets", "[plan][glossy]") {
  SceneDesc s = sphereOnFloor(RenderMode::Path, 4);
  s.materials[0] = phong(Color(0.6f), Color(0.f));  // ks = 0: a diffuse phong
  const Run a = renderWith(s, PlanMode::Auto), f = renderWith(s, PlanMode::Full);
  CHECK(skippedWithReason(a.plan, Effect::Glossy));
  CHECK(a.counters[Counters::glossy_events] == 0);
  CHECK(differingPixels(a.film, f.film) == 0);
  s.materials[0].ks = Color(0.3f);
  const Run g = renderWith(s, PlanMode::Auto);
  CHECK(g.plan.has(Effect::Glossy));
  CHECK(g.counters[Counters::glossy_events] > 0);
}

TEST_CASE("indirect: max_depth 1 gives the full image with no bounce beyond the first hit", "[plan][indirect]") {
  SceneDesc s = sphereOnFloor(RenderMode::Path, 1);
  const Run a = renderWith(s, PlanMode::Auto), f = renderWith(s, PlanMode::Full);
  CHECK(skippedWithReason(a.plan, Effect::Indirect));
  CHECK(f.plan.has(Effect::Indirect));
  CHECK(differingPixels(a.film, f.film) == 0);
  SceneDesc deep = s;
  deep.render.max_depth = 3;
  CHECK(plan(deep, deep.render).has(Effect::Indirect));
}

TEST_CASE("every albedo zero: direct and indirect light skipped, emitters and environment still seen", "[plan][black]") {
  for (RenderMode mode : {RenderMode::Path, RenderMode::Raster}) {
    CAPTURE(int(mode));
    SceneDesc s = sphereOnFloor(mode, mode == RenderMode::Raster ? 1 : 6);
    s.materials[0] = diffuse(Color(0.f), Color(2.f, 1.f, 0.5f));  // the sphere glows
    s.materials[1] = mirror(Color(0.f));                          // a black mirror floor
    s.lights.push_back(environmentLight(Color(0.1f)));
    const Run a = renderWith(s, PlanMode::Auto), f = renderWith(s, PlanMode::Full);
    CHECK(skippedWithReason(a.plan, Effect::DirectLighting));
    CHECK(skippedWithReason(a.plan, Effect::Indirect));
    CHECK(skippedWithReason(a.plan, Effect::Shadows));
    CHECK(a.counters[Counters::shadow_rays] == 0);
    CHECK(a.counters[Counters::shadow_map_passes] == 0);
    CHECK(a.counters[Counters::light_samples] == 0);
    if (mode == RenderMode::Raster) CHECK(f.counters[Counters::shadow_map_passes] > 0);
    // (Path: under auto the path also ends at the first hit, no BSDF built; no counter sees that, the
    // benchmark does.)
    CHECK(a.counters[Counters::bounce_rays] == 0);
    CHECK(maxAbsDiff(a.film, f.film) == 0.0);
    CHECK(meanValue(a.film) > 0.01);
  }
  // A microfacet is never black: Schlick's Fresnel reflects at grazing angles even with F0 = 0.
  SceneDesc s = sphereOnFloor(RenderMode::Path);
  s.materials[0] = microfacet(Color(0.f), 0.3f, 1.f);
  s.materials[1] = diffuse(Color(0.f));
  CHECK(plan(s, s.render).has(Effect::DirectLighting));
}

TEST_CASE("textures: none sampled in an untextured scene - sampled when there is one", "[plan][textures]") {
  for (RenderMode mode : {RenderMode::Path, RenderMode::Raster}) {
    CAPTURE(int(mode));
    SceneDesc s = sphereOnFloor(mode, mode == RenderMode::Raster ? 1 : 3);
    const Run a = renderWith(s, PlanMode::Auto), f = renderWith(s, PlanMode::Full);
    CHECK(skippedWithReason(a.plan, Effect::Textures));
    CHECK(a.counters[Counters::texture_samples] == 0);
    CHECK(differingPixels(a.film, f.film) == 0);
    SceneDesc t = s;
    t.materials[1] = checkerDiffuse();
    const Run ta = renderWith(t, PlanMode::Auto);
    CHECK(ta.plan.has(Effect::Textures));
    CHECK(ta.counters[Counters::texture_samples] > 0);
  }
}

TEST_CASE("environment and area lights: skipped without them, the image unchanged", "[plan][lights]") {
  SceneDesc s = sphereOnFloor(RenderMode::Path, 3);
  const Run a = renderWith(s, PlanMode::Auto), f = renderWith(s, PlanMode::Full);
  CHECK(skippedWithReason(a.plan, Effect::Environment));
  CHECK(skippedWithReason(a.plan, Effect::AreaLights));
  CHECK(skippedWithReason(a.plan, Effect::SoftShadows));
  CHECK(differingPixels(a.film, f.film) == 0);
  SceneDesc e = s;
  e.lights.push_back(environmentLight(Color(0.2f)));
  const Plan pe = plan(e, e.render);
  CHECK(pe.has(Effect::Environment));
  // A black environment lights nothing.
  e.lights.back().radiance = Color(0.f);
  CHECK_FALSE(plan(e, e.render).has(Effect::Environment));
  SceneDesc al = s;
  al.materials[0].emission = Color(3.f);
  const Plan pa = plan(al, al.render);
  CHECK(pa.has(Effect::AreaLights));
  CHECK(pa.has(Effect::SoftShadows));
}

TEST_CASE("soft shadows in raster: only with a light radius or an emitter", "[plan][raster]") {
  SceneDesc s = sphereOnFloor(RenderMode::Raster, 1);
  const Run a = renderWith(s, PlanMode::Auto), f = renderWith(s, PlanMode::Full);
  CHECK(skippedWithReason(a.plan, Effect::SoftShadows));
  CHECK(a.plan.has(Effect::ShadowMaps));
  CHECK(a.counters[Counters::shadow_map_passes] > 0);
  CHECK(differingPixels(a.film, f.film) == 0);
  s.lights[0].radius = 0.2f;
  CHECK(plan(s, s.render).has(Effect::SoftShadows));
}

TEST_CASE("antialiasing: one sample per pixel (raster: and msaa 1) is taken at the pixel centre", "[plan][aa]") {
  // An orthographic view filling the frame with a plane under a directional light: constant radiance,
  // so the sample position inside a pixel cannot matter.
  for (RenderMode mode : {RenderMode::Path, RenderMode::Raster}) {
    CAPTURE(int(mode));
    SceneDesc s = stage(32, 24, 1, mode, 1);
    s.camera.type = CameraType::Orthographic;
    s.camera.position = {0, 3, 0};
    s.camera.look_at = {0, 0, 0};
    s.camera.up = {0, 0, -1};
    s.camera.height = 2.f;
    addQuad(s, {-5, 0, 5}, {10, 0, 0}, {0, 0, -10}, addMaterial(s, diffuse(Color(0.5f))));
    LightDesc d;
    d.type = LightType::Directional;
    d.direction = glm::normalize(Vec3(0.3f, -1.f, 0.2f));
    d.irradiance = Color(3.f);
    s.lights.push_back(d);
    const Run a = renderWith(s, PlanMode::Auto), f = renderWith(s, PlanMode::Full);
    CHECK(skippedWithReason(a.plan, Effect::Antialiasing));
    CHECK(f.plan.has(Effect::Antialiasing));
    CHECK(maxAbsDiff(a.film, f.film) <= 1e-5);
    CHECK(meanValue(a.film) == Approx(0.5 * 3.0 * std::cos(std::atan2(std::hypot(0.3, 0.2), 1.0)) / kPi).epsilon(1e-3));
    SceneDesc more = s;
    more.render.spp = 2;
    CHECK(plan(more, more.render).has(Effect::Antialiasing));
    if (mode == RenderMode::Raster) {
      SceneDesc msaa = s;
      msaa.render.msaa = 4;
      CHECK(plan(msaa, msaa.render).has(Effect::Antialiasing));
    }
  }
}

TEST_CASE("shadow maps: only the rasterizer renders them", "[plan][raster]") {
  SceneDesc s = sphereOnFloor(RenderMode::Path);
  const Plan p = plan(s, s.render);
  CHECK(skippedWithReason(p, Effect::ShadowMaps));
  CHECK(p.has(Effect::Shadows));
  s.render.mode = RenderMode::Raster;
  CHECK(plan(s, s.render).has(Effect::ShadowMaps));
}

TEST_CASE("plan full: every effect on and nothing skipped, in every mode", "[plan]") {
  for (RenderMode mode : {RenderMode::Path, RenderMode::Whitted, RenderMode::Raster, RenderMode::Auto}) {
    SceneDesc s = oneSphere(mode, 1);
    s.render.spp = 1;
    s.render.plan = PlanMode::Full;
    const Plan p = plan(s, s.render);
    CHECK(p.skipped.empty());
    for (int i = 0; i < int(Effect::kCount); ++i) CHECK(p.has(Effect(i)));
    CHECK(p.mode != RenderMode::Auto);
  }
}

TEST_CASE("plan auto: every effect is either on or skipped with a reason, exactly once", "[plan]") {
  SceneDesc s = oneSphere(RenderMode::Path, 1);
  s.render.spp = 1;
  const Plan p = plan(s, s.render);
  for (int i = 0; i < int(Effect::kCount); ++i) {
    const auto n = std::count_if(p.skipped.begin(), p.skipped.end(), [&](const Plan::Skip& k) { return int(k.effect) == i; });
    CHECK(n == (p.has(Effect(i)) ? 0 : 1));
  }
  // This scene lights one sphere with a point light: only direct lighting remains.
  CHECK(p.effects() == std::vector<Effect>{Effect::DirectLighting});
}

TEST_CASE("an empty scene under a sky: only the environment is seen", "[plan]") {
  SceneDesc s = stage(16, 12, 2, RenderMode::Path, 8);
  s.lights.push_back(environmentLight(Color(0.25f, 0.5f, 1.f)));
  const Run a = renderWith(s, PlanMode::Auto), f = renderWith(s, PlanMode::Full);
  for (Effect e : {Effect::DirectLighting, Effect::Shadows, Effect::Indirect}) CHECK(skippedWithReason(a.plan, e));
  CHECK(a.plan.has(Effect::Environment));
  CHECK(differingPixels(a.film, f.film) == 0);
  CHECK(a.film.mean(3, 4).z == Approx(1.f));
}
