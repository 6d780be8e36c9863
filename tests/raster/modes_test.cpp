// Raster against the path tracer through the facade (RenderSession): the modes agree on radiometry.
#include <catch2/catch.hpp>

#include <memory>

#include "renderer/render/Render.h"

using namespace lucent;

namespace {

SceneDesc pointLightPlane(RenderMode mode, int spp) {
  SceneDesc s;
  s.film = {64, 48};
  s.camera.position = {0.4f, 2.5f, 3.f};
  s.camera.look_at = {0, 0, 0};
  s.camera.fov_y = 50.f;
  s.render.mode = mode;
  s.render.spp = spp;
  s.render.max_depth = 1;
  s.render.msaa = 4;
  MaterialDesc m;
  m.albedo.value = Color(0.6f);
  s.materials.push_back(m);
  ShapeDesc sh;
  sh.mesh.positions = {{-20, 0, -20}, {20, 0, -20}, {20, 0, 20}, {-20, 0, 20}};
  sh.mesh.normals = {{0, 1, 0}, {0, 1, 0}, {0, 1, 0}, {0, 1, 0}};
  sh.mesh.indices = {0, 2, 1, 0, 3, 2};
  s.shapes.push_back(sh);
  LightDesc l;
  l.position = {0.3f, 1.2f, -0.4f};
  l.intensity = {5.f, 3.f, 1.f};
  s.lights.push_back(l);
  return s;
}

Film renderMode(RenderMode mode, int spp) {
  RenderSession session(std::make_shared<const SceneDesc>(pointLightPlane(mode, spp)));
  Counters counters;
  StopToken stop;
  REQUIRE(session.renderSamples(0, std::uint32_t(spp), stop, counters));
  return session.film();
}

}  // namespace

TEST_CASE("raster_matches_path_max_depth_1: a point light on a diffuse plane, per pixel", "[raster][modes]") {
  const Film raster = renderMode(RenderMode::Raster, 16);
  const Film path = renderMode(RenderMode::Path, 64);
  double worst = 0;
  for (int y = 0; y < raster.height(); ++y)
    for (int x = 0; x < raster.width(); ++x) {
      const Color a = raster.mean(x, y), b = path.mean(x, y);
      for (int c = 0; c < 3; ++c) worst = std::max(worst, std::abs(double(a[c]) / b[c] - 1.0));
    }
  INFO("worst relative difference raster vs path (max_depth 1): " << worst);
  // Both estimate the pixel's box-filtered mean; the residual is the path tracer's pixel sampling noise
  // at 64 spp (measured 1.5 %).
  CHECK(worst < 0.03);
}
