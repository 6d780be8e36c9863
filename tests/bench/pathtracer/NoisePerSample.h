#pragma once
// Noise per sample (issue 13): the relative RMSE of CONTRACT §4 (eps 0.01) of a path-traced scene at
// 16/64/256 spp against a converged reference rendered here as two independent halves, whose difference
// measures (and removes in quadrature) the reference's own noise; and the mean brightness against it.
// The reference is cached on disk (regenerated when absent or when the scene, settings, size or spp
// change). Called from bench_pathtracer's main.
#include <filesystem>
#include <string>

#include "renderer/scene/SceneDesc.h"

namespace lucent::bench {

struct NoiseOptions {
  int res = 256;         // film side
  int refSpp = 16384;    // the reference's spp (two halves of refSpp / 2)
  int seeds = 2;         // measured renders per spp (different seeds), errors averaged
  bool only = false;     // --noise-only: this measurement alone
  bool skip = false;     // --noise-skip: not this measurement
  std::filesystem::path cache;  // default: <build>/bench-cache

  // If argv[i] is one of the --noise-* options, reads it (and its value) and returns the number of
  // arguments used; 0 otherwise. Throws std::runtime_error on a missing or bad value.
  int parse(int argc, char** argv, int i);
};

// Prints the reference line and the table; returns 0 (a process exit code).
int printNoisePerSample(const SceneDesc& scene, const std::string& source, const NoiseOptions& options);

}  // namespace lucent::bench
