#include "renderer/render/Render.h"

#include <optional>

#include "renderer/core/Error.h"
#include "renderer/core/MemoryBudget.h"
#include "renderer/core/Parallel.h"
#include "renderer/core/Timer.h"
#include "renderer/geometry/Camera.h"
#include "renderer/raster/Rasterizer.h"
#include "renderer/render/AdaptiveSampling.h"
#include "renderer/shading/Lights.h"
#include "renderer/shading/Materials.h"
#include "renderer/trace/FeatureTracer.h"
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
  std::optional<AdaptiveSampling> adaptive;  // render.adaptive in a trace mode
  std::optional<FeatureTracer> features;  // jobs that denoise
  Film film;  // made on first use (ensureFilm): a session that renders tiles only never needs it
  Counters setupCounters;
  double setupSeconds = 0;
  // Jobs that denoise: made at the first denoising, its buffers reused for the job.
  std::unique_ptr<Denoiser> denoiser;
  Image denoised, preview;
  std::uint64_t denoisedSpp = 0, previewSpp = 0;
  double denoisedError = -1, previewError = -1;

  Impl(std::shared_ptr<const SceneDesc> s, std::uint64_t memoryBudget)
      : scene(std::move(s)),
        budget(memoryBudget),
        plan(lucent::plan(*scene, scene->render)),
        camera(scene->camera, scene->film.width, scene->film.height),
        materials(*scene, &budget),
        lights(*scene) {}

  Film makeFilm(int w, int h) const {
    Film f(w, h);
    // Raster passes add index-less samples, whose error estimate needs the sums of squares.
    if (raster) f.keepSampleVariance();
    // The denoiser's inputs: each pixel's sample variance and the feature layers (+108 bytes a pixel).
    if (plan.denoise.enabled) {
      f.keepSampleVariance();
      f.keepFeatures();
    }
    return f;
  }
  Film& ensureFilm() {
    if (film.width() == 0 && scene->film.width > 0) {
      // Charged before it is allocated, at this job's bytes a pixel (sums of squares, feature layers).
      budget.charge(std::uint64_t(scene->film.width) * std::uint64_t(scene->film.height) * makeFilm(1, 1).bytesPerPixel(),
                    "the film");
      film = makeFilm(scene->film.width, scene->film.height);
    }
    return film;
  }
  Denoiser& ensureDenoiser() {
    if (!denoiser) denoiser = std::make_unique<Denoiser>(scene->render.threads);
    return *denoiser;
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
    // Raster passes draw whole frames (no pixel can be left out): adaptive sampling is for trace modes.
    if (m.scene->render.adaptive) m.adaptive.emplace(*m.scene->render.adaptive);
    if (m.plan.denoise.enabled) m.features.emplace(*m.ctx);
  }
  m.setupSeconds = timer.seconds();
}

RenderSession::~RenderSession() = default;

const SceneDesc& RenderSession::scene() const { return *impl_->scene; }
const Plan& RenderSession::plan() const { return impl_->plan; }
double RenderSession::setupSeconds() const { return impl_->setupSeconds; }
Film& RenderSession::film() { return impl_->ensureFilm(); }
Film RenderSession::makeFilm(int width, int height) const { return impl_->makeFilm(width, height); }
bool RenderSession::denoises() const { return impl_->plan.denoise.enabled; }
Denoiser& RenderSession::denoiser() { return impl_->ensureDenoiser(); }
double RenderSession::denoiseFinal(std::uint64_t spp) {
  Impl& m = *impl_;
  m.denoisedError = m.ensureDenoiser().denoise(m.ensureFilm(), m.denoised);
  m.denoisedSpp = spp;
  return m.denoisedError;
}
double RenderSession::denoisePreview(std::uint64_t spp) {
  Impl& m = *impl_;
  m.previewError = m.ensureDenoiser().preview(m.ensureFilm(), m.preview);
  m.previewSpp = spp;
  return m.previewError;
}
const Image& RenderSession::denoisedImage() const { return impl_->denoised; }
std::uint64_t RenderSession::denoisedSpp() const { return impl_->denoisedSpp; }
double RenderSession::denoisedError() const { return impl_->denoisedError; }
const Image& RenderSession::previewImage() const { return impl_->preview; }
std::uint64_t RenderSession::previewSpp() const { return impl_->previewSpp; }
double RenderSession::previewError() const { return impl_->previewError; }
const Film& RenderSession::film() const { return impl_->ensureFilm(); }
const Counters& RenderSession::setupCounters() const { return impl_->setupCounters; }
std::size_t RenderSession::accelBytes() const { return impl_->trace ? impl_->trace->memoryBytes() : 0; }
double RenderSession::accelBuildSeconds() const { return impl_->trace ? impl_->trace->buildSeconds() : 0.0; }
std::uint64_t RenderSession::memoryCharged() const { return impl_->budget.used(); }
std::uint64_t RenderSession::memoryBudget() const { return impl_->budget.limit(); }

AdaptiveSampling* RenderSession::adaptive() { return impl_->adaptive ? &*impl_->adaptive : nullptr; }
const AdaptiveSampling* RenderSession::adaptive() const { return impl_->adaptive ? &*impl_->adaptive : nullptr; }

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
  if (m.adaptive) {
    // The range cut at the test points: each test sees the film of exactly the samples before it,
    // wherever the passes end. The test at the range's end is applied now, so that the pass's report
    // and the next pass see its result (applying it again later is a no-op).
    const std::uint64_t end = first + count;
    for (std::uint64_t a = first; a < end;) {
      if (m.adaptive->isCheck(a)) m.adaptive->apply(m.film, a);
      const std::uint64_t b = std::min(end, m.adaptive->nextCheck(a));
      if (!renderRange(a, std::uint32_t(b - a), stop, counters)) return false;
      a = b;
    }
    if (m.adaptive->isCheck(end)) m.adaptive->apply(m.film, end);
    return true;
  }
  return renderRange(first, count, stop, counters);
}

bool RenderSession::renderRange(std::uint64_t first, std::uint32_t count, const StopToken& stop, Counters& counters) {
  Impl& m = *impl_;
  const int threads = m.scene->render.threads;
  const auto run = [&](const auto& k) {
    return parallelTiles(m.film.width(), m.film.height(), threads, stop, counters, [&](const Tile& tile, Counters& c) {
      if (m.features) renderTile(k, *m.ctx, tile, first, count, m.film, c, 0, 0, &*m.features);
      else renderTile(k, *m.ctx, tile, first, count, m.film, c);
    });
  };
  if (m.path) return run(*m.path);
  return run(*m.whitted);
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
  // A tile's test needs its neighbours' results (AdaptiveSampling::apply with `outside`): the caller
  // applies it between ranges, so a range must not span a test point.
  if (m.adaptive && m.adaptive->nextCheck(first) < first + count)
    throw Error("renderRect: samples [" + std::to_string(first) + ", " + std::to_string(first + count) +
                ") span an adaptive sampling test at " + std::to_string(m.adaptive->nextCheck(first)));
  // The rect's own 16x16 tiles, shifted to frame coordinates: the kernel sees frame pixels (its samples
  // depend on them), the film its own.
  auto shifted = [&](const Tile& t) { return Tile{t.x0 + rect.x0, t.y0 + rect.y0, t.x1 + rect.x0, t.y1 + rect.y0}; };
  const int threads = m.scene->render.threads;
  if (m.features && !out.keepsFeatures()) throw Error("renderRect: a denoising job's tile film must keep features");
  const auto run = [&](const auto& k) {
    return parallelTiles(w, h, threads, stop, counters, [&](const Tile& tile, Counters& c) {
      if (m.features) renderTile(k, *m.ctx, shifted(tile), first, count, out, c, rect.x0, rect.y0, &*m.features);
      else renderTile(k, *m.ctx, shifted(tile), first, count, out, c, rect.x0, rect.y0);
    });
  };
  if (m.path) return run(*m.path);
  return run(*m.whitted);
}

}  // namespace lucent
