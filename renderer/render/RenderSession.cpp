#include "renderer/render/Render.h"

#include <optional>

#include "renderer/core/Error.h"
#include "renderer/core/MemoryBudget.h"
#include "renderer/core/Parallel.h"
#include "renderer/core/Timer.h"
#include "renderer/geometry/Camera.h"
#include "renderer/raster/Rasterizer.h"
#include "renderer/shading/Lights.h"
#include "renderer/shading/Materials.h"
#include "renderer/trace/PathTracer.h"
#include "renderer/trace/TraceScene.h"
#include "renderer/trace/Whitted.h"

namespace lucent {

struct RenderSession::Impl {
  std::shared_ptr<const SceneDesc> scene;
  MemoryBudget budget;  // before everything it is charged for
  Plan plan;
  Camera camera;
  MaterialSet materials;
  LightSet lights;
  std::unique_ptr<TraceScene> trace;
  std::unique_ptr<Rasterizer> raster;
  std::optional<TraceContext> ctx;
  std::optional<PathTracer> path;
  std::optional<WhittedTracer> whitted;
  Film film;  // made on first use (ensureFilm): a session that renders tiles only never needs it
  Counters setupCounters;
  double setupSeconds = 0;

  Impl(std::shared_ptr<const SceneDesc> s, std::uint64_t memoryBudget)
      : scene(std::move(s)),
        budget(memoryBudget),
        plan(lucent::plan(*scene, scene->render)),
        camera(scene->camera, scene->film.width, scene->film.height),
        materials(*scene, &budget),
        lights(*scene) {}

  Film& ensureFilm() {
    if (film.width() == 0 && scene->film.width > 0) {
      const Film probe(1, 1, raster ? Film::Variance::Keep : Film::Variance::Off);
      budget.charge(std::uint64_t(scene->film.width) * std::uint64_t(scene->film.height) * probe.bytesPerPixel(), "the film");
      film = Film(scene->film.width, scene->film.height);
      // Raster passes add index-less samples, whose error estimate needs the sums of squares.
      if (raster) film.keepSampleVariance();
    }
    return film;
  }
};

RenderSession::RenderSession(std::shared_ptr<const SceneDesc> scene, std::uint64_t memoryBudget) {
  if (!scene) throw Error("RenderSession: no scene");
  Timer timer;
  impl_ = std::make_unique<Impl>(std::move(scene), memoryBudget);
  Impl& m = *impl_;
  if (m.plan.mode == RenderMode::Raster) {
    m.raster = std::make_unique<Rasterizer>(*m.scene, m.camera, m.materials, m.plan);
    // Once per job, as for TraceScene below: the passes never count degenerate primitives.
    m.setupCounters.add(Counters::degenerate_primitives, m.raster->degeneratePrimitives());
  } else {
    m.trace =
        std::make_unique<TraceScene>(*m.scene, m.plan.has(Effect::AlphaTest) ? &m.materials : nullptr, &m.budget);
    m.setupCounters.add(Counters::degenerate_primitives, m.trace->degeneratePrimitives());
    m.ctx.emplace(TraceContext{*m.scene, *m.trace, m.materials, m.lights, m.plan, m.camera});
    if (m.plan.mode == RenderMode::Whitted)
      m.whitted.emplace(*m.ctx);
    else
      m.path.emplace(*m.ctx);
  }
  m.setupSeconds = timer.seconds();
}

RenderSession::~RenderSession() = default;

const SceneDesc& RenderSession::scene() const { return *impl_->scene; }
const Plan& RenderSession::plan() const { return impl_->plan; }
double RenderSession::setupSeconds() const { return impl_->setupSeconds; }
Film& RenderSession::film() { return impl_->ensureFilm(); }
const Film& RenderSession::film() const { return impl_->ensureFilm(); }
const Counters& RenderSession::setupCounters() const { return impl_->setupCounters; }
std::size_t RenderSession::accelBytes() const { return impl_->trace ? impl_->trace->memoryBytes() : 0; }
double RenderSession::accelBuildSeconds() const { return impl_->trace ? impl_->trace->buildSeconds() : 0.0; }
std::uint64_t RenderSession::memoryCharged() const { return impl_->budget.used(); }
std::uint64_t RenderSession::memoryBudget() const { return impl_->budget.limit(); }

bool RenderSession::renderSamples(std::uint64_t first, std::uint32_t count, const StopToken& stop, Counters& counters) {
  Impl& m = *impl_;
  m.ensureFilm();
  if (count == 0) return true;
  if (m.raster) {
    for (std::uint32_t i = 0; i < count; ++i) {
      if (stop.stopRequested()) return false;
      if (!m.raster->renderPass(first + i, m.film, counters, stop)) return false;
    }
    return true;
  }
  const int threads = m.scene->render.threads;
  if (m.path) {
    const PathTracer& k = *m.path;
    return parallelTiles(m.film.width(), m.film.height(), threads, stop, counters, [&](const Tile& tile, Counters& c) {
      renderTile(k, *m.ctx, tile, first, count, m.film, c);
    });
  }
  const WhittedTracer& k = *m.whitted;
  return parallelTiles(m.film.width(), m.film.height(), threads, stop, counters, [&](const Tile& tile, Counters& c) {
    renderTile(k, *m.ctx, tile, first, count, m.film, c);
  });
}

bool RenderSession::renderRect(const Tile& rect, std::uint64_t first, std::uint32_t count, const StopToken& stop,
                               Counters& counters, Film& out) {
  Impl& m = *impl_;
  if (m.raster) throw Error("renderRect: a raster job renders whole frames only");
  const int w = rect.x1 - rect.x0, h = rect.y1 - rect.y0;
  if (rect.x0 < 0 || rect.y0 < 0 || w <= 0 || h <= 0 || rect.x1 > m.scene->film.width || rect.y1 > m.scene->film.height)
    throw Error("renderRect: rect outside the frame");
  if (out.width() != w || out.height() != h) throw Error("renderRect: film of the wrong size");
  if (count == 0) return true;
  // The rect's own 16x16 tiles, shifted to frame coordinates: the kernel sees frame pixels (its samples
  // depend on them), the film its own.
  auto shifted = [&](const Tile& t) { return Tile{t.x0 + rect.x0, t.y0 + rect.y0, t.x1 + rect.x0, t.y1 + rect.y0}; };
  const int threads = m.scene->render.threads;
  if (m.path) {
    const PathTracer& k = *m.path;
    return parallelTiles(w, h, threads, stop, counters, [&](const Tile& tile, Counters& c) {
      renderTile(k, *m.ctx, shifted(tile), first, count, out, c, rect.x0, rect.y0);
    });
  }
  const WhittedTracer& k = *m.whitted;
  return parallelTiles(w, h, threads, stop, counters, [&](const Tile& tile, Counters& c) {
    renderTile(k, *m.ctx, shifted(tile), first, count, out, c, rect.x0, rect.y0);
  });
}

}  // namespace lucent
