#include "renderer/core/Allocator.h"

#include <algorithm>
#include <thread>

#if defined(__GLIBC__)
#include <malloc.h>
#endif

namespace lucent {

bool retainLargeAllocations() {
#if defined(__GLIBC__)
  // mmap only above 32 MiB (glibc caps M_MMAP_THRESHOLD there); give the heap top back only once
  // more than 256 MiB of it is free, so films and payloads freed after a pass are reused resident.
  const bool mmap_ok = mallopt(M_MMAP_THRESHOLD, int(kRetainedBlockBytes)) == 1;
  const bool trim_ok = mallopt(M_TRIM_THRESHOLD, 256 << 20) == 1;
  // One arena a core instead of glibc's eight: every arena keeps its own freed blocks under the policy
  // above, and a server's request threads (each encoding partial PNGs, reading checkpoints) would
  // otherwise each hold their own copy of those blocks.
  const int cores = int(std::max(2u, std::thread::hardware_concurrency()));
  const bool arena_ok = mallopt(M_ARENA_MAX, cores) == 1;
  return mmap_ok && trim_ok && arena_ok;
#else
  return false;
#endif
}

}  // namespace lucent
