#pragma once
// CPU seconds of this process (user + system): on a shared machine, wall-clock rates understate the
// renderer; work per CPU-second is nearly load-independent. Shared by bench_pathtracer and EmbreeRays.
#include <sys/resource.h>

namespace lucent::bench {

inline double cpuSeconds() {
  rusage u{};
  getrusage(RUSAGE_SELF, &u);
  return double(u.ru_utime.tv_sec + u.ru_stime.tv_sec) + 1e-6 * double(u.ru_utime.tv_usec + u.ru_stime.tv_usec);
}

}  // namespace lucent::bench
