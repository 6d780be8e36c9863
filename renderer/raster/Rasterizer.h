#pragma once
// The software rasterization pipeline (render.mode raster), built the way a GPU works: vertex stage,
// homogeneous clipping, edge-function rasterization with a top-left rule, per-sample depth, MSAA,
// fragment shading through shading/, shadow maps. Raster buffers are built once per job.
#include <cstdint>
#include <memory>

#include "renderer/core/Counters.h"
#include "renderer/core/StopToken.h"
#include "renderer/geometry/Camera.h"
#include "renderer/image/Film.h"
#include "renderer/scene/Plan.h"
#include "renderer/shading/Lights.h"
#include "renderer/shading/Materials.h"

namespace lucent {

// What a pass writes to the film: the radiance, or a diagnostic channel (tests, debugging).
enum class RasterAov {
  Radiance,
  ShadowVisibility,  // shadow-map visibility of the first shadowed light (1 = lit, background 1)
  Uv,                // interpolated uv in red/green
  Normal,            // shading normal * 0.5 + 0.5
};

// Where a pass spent its time (for benchmarks and profiling; measuring costs a few clock reads per tile).
struct RasterPassTimes {
  double vertexMs = 0;     // wall: the vertex stage, which runs once per job (in the constructor), not per pass
  double geometryMs = 0;   // wall: clipping, setup and binning
  double tilesMs = 0;      // wall: the tile stage (rasterization, shading and the resolve into the film)
  double rasterCpuMs = 0;  // CPU, summed over threads: rasterization and shading inside the tile stage
  double resolveCpuMs = 0;  // CPU, summed over threads: the MSAA resolve and the film update
};

// The sphere's tessellation in the rasterizer (adaptive: about 4 pixels per edge along its silhouette):
// (nLon + 1) x (nLat + 1) vertices, 2 nLon nLat triangles. Shared with the memory estimate.
struct SphereTessellation {
  int nLon, nLat;
};
SphereTessellation sphereTessellation(const Camera& camera, const ShapeDesc& shape);

class Rasterizer {
public:
  Rasterizer(const SceneDesc& scene, const Camera& camera, const MaterialSet& materials, const Plan& plan);
  ~Rasterizer();

  // One progressive pass: a full frame with the sub-pixel jitter of `sampleIndex` (so passes supersample
  // and converge), MSAA resolved, added to the film as one sample per pixel. Deterministic per index.
  // Returns false if stopped.
  bool renderPass(std::uint64_t sampleIndex, Film& film, Counters& counters, const StopToken& stop);

  void setAov(RasterAov aov);
  const RasterPassTimes& lastPassTimes() const;
  // Shadow maps are rendered once per job, by the constructor; their faces are counted in the
  // counters of the first renderPass (shadow_map_passes).
  int shadowMapCount() const;
  std::size_t triangleCount() const;  // after tessellating spheres, without the degenerate ones
  // Primitives dropped at build (geometry/Degenerate.h: the definition TraceScene uses), once per job:
  // the job adds this to its setup counters; renderPass never counts degenerate_primitives.
  std::uint64_t degeneratePrimitives() const;

private:
  struct Impl;
  std::unique_ptr<Impl> impl_;
};

}  // namespace lucent
