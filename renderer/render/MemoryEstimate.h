#pragma once
// The memory a job will take, estimated from its description before its textures are read, its BVH or
// raster buffers built and its film allocated (issue 27): lucentd refuses a job over --max-job-memory
// with 422 over_memory_budget, `lucent render` with exit 2, both naming the estimate and the budget.
// The geometry is counted as parsed (the scene's meshes are in memory once the document is: their
// triangle count is bounded by --max-triangles); textures from their files' headers only.
//
// One function for every part a job allocates, so that a part added later extends it here, not
// beside it: the denoiser (helper "denoise") adds its feature buffers to `features` in
// estimateMemory() (MemoryEstimate.cpp), next to the film whose passes they follow.
#include <cstdint>
#include <string>

#include "renderer/scene/SceneDesc.h"

namespace lucent {

struct MemoryEstimate {
  std::uint64_t film = 0;      // accumulation film (with sample variance for raster), partial images
  std::uint64_t geometry = 0;  // the scene's meshes as parsed
  std::uint64_t accel = 0;     // trace: the BVH and its triangle records; raster: vertex and tile buffers, shadow maps
  std::uint64_t textures = 0;  // texels with their mips (shading/Texture.h storage), from the headers
  std::uint64_t features = 0;  // a denoising job's feature layers, denoiser planes and denoised images
  std::uint64_t working = 0;   // per-thread scratch
  std::uint64_t total() const { return film + geometry + accel + textures + features + working; }
  // "1.2 GiB (film 48.0 MiB, geometry 1.0 KiB, BVH 2.0 KiB, textures 1.1 GiB, working 8.0 MiB)"
  std::string describe() const;
};

// Reads the header of every texture file the materials use (none is decoded). A header that cannot
// be read counts nothing: loading that file fails the job with its own error, as before.
MemoryEstimate estimateMemory(const SceneDesc& scene);

}  // namespace lucent
