#pragma once
// Wall-clock stopwatch on the steady clock (never goes backwards when the system clock is adjusted),
// and the calling thread's CPU time.
#include <time.h>

#include <chrono>
#include <cstdint>

namespace lucent {

// CPU time of the calling thread (CLOCK_THREAD_CPUTIME_ID), nanoseconds: unlike wall time, not inflated
// by other processes on a shared machine.
inline std::int64_t threadCpuNs() {
  timespec ts{};
  clock_gettime(CLOCK_THREAD_CPUTIME_ID, &ts);
  return std::int64_t(ts.tv_sec) * 1000000000 + ts.tv_nsec;
}

class Timer {
public:
  Timer() : start_(Clock::now()) {}
  void reset() { start_ = Clock::now(); }
  double seconds() const { return std::chrono::duration<double>(Clock::now() - start_).count(); }

private:
  using Clock = std::chrono::steady_clock;
  Clock::time_point start_;
};

}  // namespace lucent
