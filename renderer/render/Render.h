#pragma once
// The facade: the only header the server and the CLI need to render. One RenderSession is one job: it
// prepares the scene once (BVH or raster buffers, mip chains), owns the film and every per-job buffer,
// and renders ranges of samples into the film. render() drives passes until a stop condition.
#include <cstdint>
#include <functional>
#include <memory>
#include <optional>
#include <string>
#include <vector>

#include "renderer/core/Counters.h"
#include "renderer/core/Parallel.h"
#include "renderer/core/StopToken.h"
#include "renderer/denoise/Denoiser.h"
#include "renderer/image/Film.h"
#include "renderer/render/AdaptiveSampling.h"
#include "renderer/render/Eta.h"
#include "renderer/scene/Plan.h"
#include "renderer/scene/SceneDesc.h"

namespace lucent {

struct RenderReport {
  RenderMode mode = RenderMode::Path;
  std::uint64_t spp = 0;
  std::uint64_t target_spp = 0;
  double seconds = 0;        // rendering alone
  double setup_seconds = 0;  // parsing (if the caller adds it) + preparation
  std::vector<PassReport> passes;
  Plan plan;
  Counters counters;
  std::string stop_reason;   // "spp", "seconds", "target_error", "converged" (adaptive), "cancelled"
  double eta_seconds = -1;   // predicted seconds until the stop condition (-1: unknown)
  double progress = 0;       // 0..1, honest: log-error fraction for target_error
  // Extension: the acceleration structure of trace modes (0 for raster).
  double accel_build_seconds = 0;
  std::size_t accel_bytes = 0;
  std::vector<SceneWarning> warnings;  // the scene's (parts of imported files that were ignored)
  // Adaptive sampling (render.adaptive in a trace mode): the resolved settings and where the film is.
  struct Adaptive {
    double threshold = 0;
    int min_spp = 0;
    AdaptiveStats stats;
  };
  std::optional<Adaptive> adaptive;
  // Jobs that denoise: seconds spent denoising (previews and the final NFOR; not in `seconds`), and the
  // final image's error estimate (-1: not denoised, e.g. cancelled).
  double denoise_seconds = 0;
  double denoised_error = -1;
};

class RenderSession {
public:
  // `memory_budget` (bytes, 0 = none): the job's budget (core/MemoryBudget.h). The film, the texels and
  // the BVH are charged to it before they are allocated; past it the constructor (or the film's first
  // use) throws SceneError of kind OverMemoryBudget. Check estimateMemory() first (MemoryEstimate.h):
  // this is the second line, for a file whose header lied or that changed since.
  explicit RenderSession(std::shared_ptr<const SceneDesc> scene, std::uint64_t memory_budget = 0);
  ~RenderSession();
  RenderSession(const RenderSession&) = delete;
  RenderSession& operator=(const RenderSession&) = delete;

  const SceneDesc& scene() const;
  const Plan& plan() const;
  double setupSeconds() const;
  Film& film();
  const Film& film() const;
  // Work done while preparing (e.g. degenerate_primitives dropped from the BVH); render() starts its
  // report's counters from these.
  const Counters& setupCounters() const;
  // Bytes the acceleration structure allocated (0 for raster) and its build time.
  std::size_t accelBytes() const;
  double accelBuildSeconds() const;
  // A film of this job's kind (the sample variance and feature layers a denoising job keeps), for tiles
  // of a split job (renderRect).
  Film makeFilm(int width, int height) const;

  // Jobs that denoise (plan().denoise.enabled). render() runs the preview filter after the passes its
  // time budget allows and NFOR after the last one; the images stay here, with their estimates.
  // denoiseFinal() / denoisePreview() run them now on the session's film (`spp` labels the result).
  bool denoises() const;
  double denoiseFinal(std::uint64_t spp);
  double denoisePreview(std::uint64_t spp);
  const Image& denoisedImage() const;  // NFOR's (empty until denoiseFinal ran)
  std::uint64_t denoisedSpp() const;   // 0: none
  double denoisedError() const;
  const Image& previewImage() const;   // the preview filter's latest (empty: none yet)
  std::uint64_t previewSpp() const;    // 0: none
  double previewError() const;
  Denoiser& denoiser();
  // What the job's buffers were charged so far (films, texels, BVH), and its budget (0 = none).
  std::uint64_t memoryCharged() const;
  std::uint64_t memoryBudget() const;

  // Adds samples [first, first + count) of every pixel to the film. A pure function of (scene, seed,
  // sample indices): the same range gives the same sums with any thread count or worker.
  // Returns false if stopped early (the film then holds whole tiles only, and must be discarded or
  // the pass re-run; the scheduler in render() handles this).
  bool renderSamples(std::uint64_t first, std::uint32_t count, const StopToken& stop, Counters& counters);
  // The same for the frame pixels [x0, x1) x [y0, y1) of `rect` only, into `out`: a film of the rect's
  // size whose pixel (0, 0) is the rect's corner (a tile of a job split across workers). Its pixels get
  // the same sums as the session film's would: pasted side by side, tiles make the whole film. Trace
  // modes only (a raster pass draws the whole frame): throws Error otherwise. The session's own film is
  // not touched, nor allocated (it is made on first use), so a worker of a 4K job holds only a tile.
  // With adaptive sampling the range must not span a test point (AdaptiveSampling::nextCheck): the
  // caller tests the tile between ranges, with its neighbours' results.
  bool renderRect(const Tile& rect, std::uint64_t first, std::uint32_t count, const StopToken& stop,
                  Counters& counters, Film& out);

  // The job's adaptive sampling (render.adaptive in a trace mode), or nullptr. renderSamples applies its
  // tests to the session's film at every test point.
  AdaptiveSampling* adaptive();
  const AdaptiveSampling* adaptive() const;

private:
  bool renderRange(std::uint64_t first, std::uint32_t count, const StopToken& stop, Counters& counters);
  struct Impl;
  std::unique_ptr<Impl> impl_;
};

// The effect plan of a job. PlanMode::Full = every effect on, for comparison with the automatic plan.
Plan plan(const SceneDesc& scene, const RenderSettings& settings);

// Called after every pass with the accumulated film (the callback must not keep the reference).
using PassCallback = std::function<void(const Film& film, const RenderReport& report)>;

struct RenderOptions {
  std::uint64_t start_spp = 0;  // resume: samples already in the film
  double start_seconds = 0;     // resume: render seconds already spent
};

RenderReport render(RenderSession& session, const PassCallback& onPass, const StopToken& stop,
                    const RenderOptions& options = {});

}  // namespace lucent
