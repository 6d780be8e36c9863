#pragma once
// The ETA of a target_error job: when the scheduler's passes will bring the film's error estimate down
// to the target. Split from render() so that the benchmark (tests/bench/eta) can replay recorded jobs
// through it and a unit test can check its properties on synthetic pass logs.
#include <cstdint>
#include <optional>
#include <vector>


namespace lucent {

struct PassReport {
  std::uint64_t spp = 0;  // cumulative samples per pixel after this pass
  double seconds = 0;     // cumulative render seconds after this pass
  double error = 0;       // the film's own relative error estimate after this pass
};

// Seconds from the last pass of `passes` until the job reaches `target` (its error estimate at or below
// it), rendering at `secondsPerSpp`; nullopt while the passes do not show the error falling yet. 0 once
// the last pass is at the target.
std::optional<double> targetErrorEta(const std::vector<PassReport>& passes, double target, double secondsPerSpp);

// Seconds per spp over the latest half of the job's samples (from the last pass at or below half the
// current spp), else `fallback`. Per-pass costs (waking the threads, the film's error estimate) weigh on
// the first, tiny passes, so the job's whole-run rate overstates what the coming, larger passes cost.
double recentSecondsPerSpp(const std::vector<PassReport>& passes, double fallback);

}  // namespace lucent
