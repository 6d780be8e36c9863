#pragma once
// Renders a SceneDesc through the trace kernels directly (no facade), for the trace tests.
#include <memory>

#include "renderer/core/Parallel.h"
#include "renderer/image/Film.h"
#include "renderer/trace/PathTracer.h"
#include "renderer/trace/Whitted.h"

namespace lucent::test {

inline Plan fullPlan(RenderMode mode = RenderMode::Path) {
  Plan p;
  for (bool& e : p.enabled) e = true;
  p.mode = mode;
  return p;
}

struct Rendered {
  Image image;
  Counters counters;
};

inline Rendered renderTrace(const SceneDesc& scene, int threads = 2) {
  const Plan plan = fullPlan(scene.render.mode);
  const Camera camera(scene.camera, scene.film.width, scene.film.height);
  const MaterialSet materials(scene);
  const LightSet lights(scene);
  const TraceScene geometry(scene);
  const TraceContext ctx{scene, geometry, materials, lights, plan, camera};
  Film film(scene.film.width, scene.film.height);
  Counters counters;
  StopToken stop;
  if (scene.render.mode == RenderMode::Whitted) {
    const WhittedTracer k(ctx);
    parallelTiles(film.width(), film.height(), threads, stop, counters,
                  [&](const Tile& t, Counters& c) { renderTile(k, ctx, t, 0, scene.render.spp, film, c); });
  } else {
    const PathTracer k(ctx);
    parallelTiles(film.width(), film.height(), threads, stop, counters,
                  [&](const Tile& t, Counters& c) { renderTile(k, ctx, t, 0, scene.render.spp, film, c); });
  }
  return {film.resolve(), counters};
}

inline double meanOf(const Image& img) {
  double s = 0;
  for (float v : img.rgb) s += v;
  return s / double(img.rgb.size());
}

}  // namespace lucent::test
