// The Embree-only yardstick of bench_pathtracer (EmbreeRays.cpp) must trace the ray mix Lucent traces:
// on 2026-12-20 it still ended its paths with the roulette Lucent had replaced (max beta instead of
// sqrt(max beta)) and cast shadow rays to the back of the one-sided lamp, so it timed a shallower mix
// (2.26 bounce / 1.91 shadow rays per camera ray against Lucent's 2.43 / 2.01) without anyone noticing.
#include <catch2/catch.hpp>

#include <filesystem>
#include <memory>

#include "renderer/render/Render.h"
#include "renderer/scene/SceneParser.h"
#include "tests/bench/pathtracer/EmbreeRays.h"

using namespace lucent;

TEST_CASE("bench_pathtracer's Embree-only rays have Lucent's mix on the classic Cornell box", "[bench][pathtracer]") {
  SceneDesc scene = loadSceneFile(std::filesystem::path(LUCENT_SOURCE_DIR) / "scenes" / "cornell.json");
  scene.film = {64, 64};
  scene.render.spp = 16;
  scene.render.threads = 1;
  scene.render.seconds.reset();
  scene.render.target_error.reset();
  RenderSession session(std::make_shared<SceneDesc>(scene));
  StopToken stop;
  const Counters c = render(session, {}, stop).counters;
  const double camera = double(c[Counters::camera_rays]);
  REQUIRE(camera == 64.0 * 64.0 * 16.0);
  const double lucentBounce = double(c[Counters::bounce_rays]) / camera;
  const double lucentShadow = double(c[Counters::shadow_rays]) / camera;

  // 65 536 camera rays in each; per camera ray the counts have a standard deviation of about 2, so
  // either mean is within 0.5 % at 3 sigma. 3 % is far below the 7 % / 5 % the old rules were off by.
  const bench::EmbreeRates e = bench::measureEmbree(scene, 1, 0.0, 65'536);
  REQUIRE(e.cameraRays == 65'536u);
  const double embreeBounce = double(e.bounceRays) / double(e.cameraRays);
  const double embreeShadow = double(e.shadowRays) / double(e.cameraRays);
  INFO("bounce per camera ray: Lucent " << lucentBounce << ", Embree-only " << embreeBounce);
  INFO("shadow per camera ray: Lucent " << lucentShadow << ", Embree-only " << embreeShadow);
  CHECK(embreeBounce == Approx(lucentBounce).epsilon(0.03));
  CHECK(embreeShadow == Approx(lucentShadow).epsilon(0.03));
  // Every kind was traced at a positive rate.
  CHECK(e.camera1 > 0.0);
  CHECK(e.camera16 > 0.0);
  CHECK(e.bounce > 0.0);
  CHECK(e.shadow > 0.0);
}
