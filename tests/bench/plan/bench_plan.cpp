// Time saved by effect planning (issue 6): every scene is rendered with --plan auto and --plan full,
// alternating (auto, full, auto, full, ...) so that both see the same machine load, and the medians of
// the render seconds (and of the preparation seconds) are printed side by side, with the counters that
// show the work skipped. Prints figures; asserts nothing.
#include <algorithm>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <filesystem>
#include <memory>
#include <string>
#include <vector>

#include "renderer/render/Render.h"
#include "renderer/scene/SceneParser.h"
#include "tests/trace/SceneBuilders.h"

using namespace lucent;
using namespace lucent::test;

namespace {

struct Sample {
  double render = 0, setup = 0;
  Counters counters;
  std::string skipped;
};

Sample runOnce(const SceneDesc& scene, PlanMode pm) {
  SceneDesc s = scene;
  s.render.plan = pm;
  auto desc = std::make_shared<const SceneDesc>(std::move(s));
  RenderSession session(desc);
  const RenderReport r = render(session, {}, StopToken{});
  Sample out{r.seconds, session.setupSeconds(), r.counters, {}};
  for (const Plan::Skip& k : r.plan.skipped) {
    if (!out.skipped.empty()) out.skipped += ",";
    out.skipped += std::string(effectName(k.effect));
  }
  return out;
}

double median(std::vector<double> v) {
  std::sort(v.begin(), v.end());
  const std::size_t n = v.size();
  return n % 2 ? v[n / 2] : 0.5 * (v[n / 2 - 1] + v[n / 2]);
}

LightDesc point(Vec3 p, Color I, bool shadows = true) {
  LightDesc l;
  l.position = p;
  l.intensity = I;
  l.shadows = shadows;
  return l;
}

LightDesc environment(Color L) {
  LightDesc l;
  l.type = LightType::Environment;
  l.radiance = L;
  return l;
}

SceneDesc stage(RenderMode mode, int spp, int maxDepth) {
  SceneDesc s;
  s.film = {256, 192};
  s.camera.position = {0, 2, 4};
  s.camera.look_at = {0, 0.5f, 0};
  s.camera.fov_y = 45.f;
  s.render.mode = mode;
  s.render.spp = spp;
  s.render.max_depth = maxDepth;
  return s;
}

// Plan-sensitive scenes: each has an effect the planner can prove irrelevant.
std::vector<std::pair<std::string, SceneDesc>> builtinScenes(int spp) {
  std::vector<std::pair<std::string, SceneDesc>> out;
  {  // A single sphere seen from outside under a sun-like point light and a sky: no shadow rays.
    SceneDesc s = stage(RenderMode::Path, spp, 8);
    addSphere(s, {0, 0.5f, 0}, 0.8f, addMaterial(s, diffuse(Color(0.7f))));
    s.lights.push_back(point({2, 3, 2}, Color(20.f)));
    s.lights.push_back(environment(Color(0.4f, 0.5f, 0.6f)));
    out.emplace_back("sphere+sky (path)", s);
    s.render.mode = RenderMode::Whitted;
    s.render.max_depth = 4;
    out.emplace_back("sphere+sky (whitted)", s);
  }
  {  // One planar mesh of 80 000 triangles (a tessellated floor) under four lights: no shadow rays.
    SceneDesc s = stage(RenderMode::Path, spp, 4);
    ShapeDesc floor;
    floor.type = ShapeType::Mesh;
    const int n = 200;
    for (int j = 0; j <= n; ++j)
      for (int i = 0; i <= n; ++i)
        floor.mesh.positions.push_back(Vec3(-4.f + 8.f * float(i) / n, 0.f, -4.f + 8.f * float(j) / n));
    for (int j = 0; j < n; ++j)
      for (int i = 0; i < n; ++i) {
        const std::uint32_t a = std::uint32_t(j * (n + 1) + i), b = a + 1, c = a + std::uint32_t(n + 1), d = c + 1;
        floor.mesh.indices.insert(floor.mesh.indices.end(), {a, c, d, a, d, b});
      }
    floor.material = addMaterial(s, diffuse(Color(0.6f)));
    floor.pointer = "/shapes/0";
    s.shapes.push_back(std::move(floor));
    for (int k = 0; k < 4; ++k)
      s.lights.push_back(point({-2.f + 1.3f * float(k), 1.5f, 1.f - 0.5f * float(k)}, Color(4.f)));
    out.emplace_back("planar floor 80k tris (path)", s);
  }
  {  // A sphere on a floor, lights with shadows: false.
    SceneDesc s = stage(RenderMode::Path, spp, 6);
    addSphere(s, {0, 0.5f, 0}, 0.5f, addMaterial(s, diffuse(Color(0.7f))));
    addQuad(s, {-3, 0, 3}, {6, 0, 0}, {0, 0, -6}, addMaterial(s, diffuse(Color(0.5f))));
    s.lights.push_back(point({2, 3, 2}, Color(20.f), false));
    s.lights.push_back(point({-2, 3, 1}, Color(10.f), false));
    out.emplace_back("shadows:false (path)", s);
  }
  {  // Black surfaces and glowing spheres (an emission-only scene): no direct or indirect light.
    SceneDesc s = stage(RenderMode::Path, spp, 8);
    const int black = addMaterial(s, diffuse(Color(0.f)));
    addQuad(s, {-3, 0, 3}, {6, 0, 0}, {0, 0, -6}, black);
    for (int i = 0; i < 3; ++i)
      addSphere(s, {-1.2f + 1.2f * float(i), 0.4f, 0}, 0.35f,
                addMaterial(s, diffuse(Color(0.f), Color(1.f + float(i), 1.f, 2.f - float(i)))));
    s.lights.push_back(point({0, 3, 2}, Color(20.f)));
    out.emplace_back("black+emitters (path)", s);
  }
  {  // The rasterizer on a single sphere: no shadow map.
    SceneDesc s = stage(RenderMode::Raster, std::max(1, spp / 4), 1);
    s.film = {512, 384};
    s.render.msaa = 4;
    s.render.shadow_map_size = 2048;
    addSphere(s, {0, 0.5f, 0}, 0.8f, addMaterial(s, diffuse(Color(0.7f))));
    s.lights.push_back(point({2, 3, 2}, Color(20.f)));
    s.lights.push_back(point({-2, 3, -1}, Color(10.f)));
    out.emplace_back("sphere (raster)", s);
  }
  return out;
}

}  // namespace

int main(int argc, char** argv) {
  int runs = 5, spp = 16, threads = 0;
  std::string only;  // run only the scenes whose name contains this
  std::filesystem::path dir = std::filesystem::path(LUCENT_SOURCE_DIR) / "scenes";
  for (int i = 1; i < argc; ++i) {
    if (!std::strcmp(argv[i], "--runs") && i + 1 < argc) runs = std::max(1, std::atoi(argv[++i]));
    else if (!std::strcmp(argv[i], "--spp") && i + 1 < argc) spp = std::max(1, std::atoi(argv[++i]));
    else if (!std::strcmp(argv[i], "--threads") && i + 1 < argc) threads = std::atoi(argv[++i]);
    else if (!std::strcmp(argv[i], "--scenes") && i + 1 < argc) dir = argv[++i];
    else if (!std::strcmp(argv[i], "--only") && i + 1 < argc) only = argv[++i];
    else {
      std::fprintf(stderr, "usage: bench_plan [--runs N] [--spp N] [--threads N] [--scenes DIR] [--only NAME]\n");
      return 2;
    }
  }

  std::vector<std::pair<std::string, SceneDesc>> scenes;
  std::vector<std::filesystem::path> files;
  for (const auto& e : std::filesystem::directory_iterator(dir))
    if (e.path().extension() == ".json") files.push_back(e.path());
  std::sort(files.begin(), files.end());
  for (const auto& f : files) {
    try {
      SceneDesc s = loadSceneFile(f);
      // The example scenes at their own settings except spp (raster: passes) so a run stays short.
      s.render.spp = s.render.mode == RenderMode::Raster ? std::min(s.render.spp, std::max(1, spp / 4)) : spp;
      scenes.emplace_back(f.filename().string(), std::move(s));
    } catch (const std::exception& ex) {
      std::fprintf(stderr, "skipping %s: %s\n", f.string().c_str(), ex.what());
    }
  }
  for (auto& b : builtinScenes(spp)) scenes.push_back(std::move(b));

  std::printf("bench_plan: %d runs per plan (alternating auto/full), median seconds (render: passes only; setup: BVH / raster buffers / shadow maps); spp %d (raster %d passes)\n",
              runs, spp, std::max(1, spp / 4));
  std::printf("| scene | mode | render auto s | render full s | saved | setup auto / full s | shadow rays auto / full | shadow-map passes auto / full | skipped by auto |\n");
  std::printf("|---|---|---:|---:|---:|---:|---:|---:|---|\n");
  for (auto& [name, scene] : scenes) {
    if (!only.empty() && name.find(only) == std::string::npos) continue;
    scene.render.threads = threads;
    scene.render.seconds.reset();
    scene.render.target_error.reset();
    std::vector<double> ta, tf, sa, sf;
    Sample a, f;
    for (int r = 0; r < runs; ++r) {
      a = runOnce(scene, PlanMode::Auto);
      f = runOnce(scene, PlanMode::Full);
      ta.push_back(a.render);
      tf.push_back(f.render);
      sa.push_back(a.setup);
      sf.push_back(f.setup);
    }
    const double ma = median(ta), mf = median(tf), msa = median(sa), msf = median(sf);
    const Plan p = plan(scene, scene.render);
    std::printf("| %s | %s | %.3f | %.3f | %+.1f%% | %.3f / %.3f | %llu / %llu | %llu / %llu | %s |\n", name.c_str(),
                p.mode == RenderMode::Raster ? "raster" : p.mode == RenderMode::Whitted ? "whitted" : "path", ma, mf,
                mf > 0 ? 100.0 * (mf - ma) / mf : 0.0, msa, msf,
                static_cast<unsigned long long>(a.counters[Counters::shadow_rays]),
                static_cast<unsigned long long>(f.counters[Counters::shadow_rays]),
                static_cast<unsigned long long>(a.counters[Counters::shadow_map_passes]),
                static_cast<unsigned long long>(f.counters[Counters::shadow_map_passes]), a.skipped.c_str());
    std::fflush(stdout);
  }
  return 0;
}
