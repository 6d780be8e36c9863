#pragma once
// Adaptive sampling (render.adaptive), after Cycles (kernel/film/adaptive_sampling.h and
// integrator/adaptive_sampling.cpp): every kStep samples, from min_spp on, each pixel still sampling is
// tested on its own noise, and a pixel whose whole 3x3 neighbourhood passes takes no more samples.
//
// The test of one pixel: e = sum over RGB of |I - A| / (1e-4 + sqrt(L)) (L < 1) or / (1e-4 + L) (L >= 1),
// with I the pixel's mean, L = I.r + I.g + I.b and A the estimate from half of its samples; the pixel
// passes when e < 5 x threshold (Cycles' factor, so that thresholds mean what they mean there).
//
// A is not Cycles' "every other sample": with the Owen-scrambled Sobol sampler the even-indexed samples
// of a pixel all lie in one half of the pixel (the first dimension is a scrambled van der Corput
// sequence), so at an edge A and I differ by the difference of the two half-pixels however many samples
// there are, and edge pixels would never pass. Cycles forces PMJ sampling, whose even samples are well
// spread, for the same reason. Here the halves are those the film's error estimate already keeps
// (Film.h): the samples before the pixel's live octave [0, 2^j) and those in it [2^j, n), both aligned
// power-of-two blocks, i.e. nets, so A costs no memory. For halves of n1 and n2 samples, I - A is scaled
// by sqrt(n1 / n2) (A = the older part): for independent samples its variance is then var(I), as for
// Cycles' equal halves, at every split (at n a power of two the halves are equal and the scale is 1).
//
// What a test decides is a pure function of the film at that sample count: samples never depend on the
// thread count. A film that is one tile of a frame is tested with its neighbours' border results
// (apply's `outside`, borderResults), which is what a split farm job would need; the Redis farm
// (server/jobs/redis) does not split adaptive jobs today: it renders each as one range [0, spp) on one
// worker, so its image is the single session's (docs/scale-out.md).
// Converged is final: a converged pixel never samples again (Cycles may revive one whose neighbour fails
// a later test; final flags keep a tile that has fully converged from depending on later tests of its
// neighbours, which the farm could not otherwise finish early).
#include <cstdint>
#include <functional>
#include <string>
#include <vector>

#include "renderer/image/Film.h"
#include "renderer/scene/SceneDesc.h"

namespace lucent {

class AdaptiveSampling {
public:
  static constexpr int kStep = 16;         // samples between tests (Cycles' adaptive_step)
  static constexpr double kScale = 5.0;    // the test's threshold is kScale x the scene's (as Cycles)

  explicit AdaptiveSampling(const AdaptiveSettings& settings);

  double threshold() const { return threshold_; }
  // min_spp as given, or derived from the threshold as Cycles does: ceil(16 / threshold^0.3), at least 4
  // (0.1 -> 32, 0.01 -> 64, 0.001 -> 128).
  int minSpp() const { return minSpp_; }
  static int automaticMinSpp(double threshold);

  // Tests run when the pixels still sampling hold `spp` samples, for spp a multiple of kStep >= min_spp.
  bool isCheck(std::uint64_t spp) const { return spp >= firstCheck_ && spp % kStep == 0; }
  std::uint64_t firstCheck() const { return firstCheck_; }
  // The first test point after `spp`.
  std::uint64_t nextCheck(std::uint64_t spp) const {
    return spp < firstCheck_ ? firstCheck_ : (spp / kStep + 1) * kStep;
  }

  // The test of one pixel of `film` on its own samples (true for a pixel already converged; false for one
  // without both halves).
  bool pixelPasses(const Film& film, int x, int y) const;
  double pixelError(const Film& film, int x, int y) const;  // e above; infinity without both halves

  // Frame pixels outside the film's rect: their test results (a tile of a split job asks its neighbours'
  // border results); pixels outside the frame are never asked.
  using Outside = std::function<bool(int frameX, int frameY)>;

  // Applies the test at `spp` to `film`, which holds samples [0, spp) of the frame pixels
  // [x0, x0 + width) x [y0, y0 + height) of a frameWidth x frameHeight frame: marks converged every pixel
  // whose 3x3 neighbourhood (within the frame) passes. `outside` is needed when the film is not the
  // whole frame. Applied once per sample count (Film::checkedAt). Returns the pixels newly converged.
  std::uint64_t apply(Film& film, std::uint64_t spp, int x0 = 0, int y0 = 0, int frameWidth = -1,
                      int frameHeight = -1, const Outside* outside = nullptr);

  // The test results of the pixels on the border of `film` (a tile): its top row, bottom row, left
  // column and right column, one bit each in that order, packed LSB first. What a tile's neighbours need.
  std::string borderResults(const Film& film) const;
  // Reads bit (x, y) (tile coordinates, on the border of a w x h tile) of borderResults().
  static bool borderBit(const std::string& bits, int w, int h, int x, int y);

private:
  double threshold_;
  int minSpp_;
  std::uint64_t firstCheck_;
  std::vector<std::uint8_t> pass_;  // scratch: the raw results with a one-pixel apron, per job
};

// Mean samples per pixel and the share of pixels converged, for reports.
struct AdaptiveStats {
  double mean_spp = 0;
  double converged = 0;  // 0..1
};
AdaptiveStats adaptiveStats(const Film& film);

}  // namespace lucent
