#pragma once
// Process-wide allocator policy for the binaries (lucentd, lucent), called once at the top of main().
//
// Films, serialized films and Redis payloads are megabytes each and are allocated and freed once per
// pass or range. With glibc's defaults every such block is a fresh mmap (or heap top that is trimmed
// back to the kernel on free), so each reuse faults in every page again: about 10 us per 4 KiB page
// here, 9 ms per 256x256 film copy. Keeping freed blocks of up to kRetainedBlockBytes in the heap and
// trimming it only past 256 MiB free turns those into reuses of resident memory. Measured (Redis worker, Cornell 256x256
// 32 spp, 1 thread, 32 ranges): 5.6 s -> 3.2 s per job (median of 3; the render alone is 2.6 s).
// The cost: up to 256 MiB of freed heap stays resident, in each malloc arena; so there is one arena a core
// (glibc: eight), which took an embedded lucentd's 3840x2160 8-spp job from 574 to 554 MiB peak RSS
// (MALLOC_ARENA_MAX=2, `tests/bench/bigframe/run.sh build 3840 2160 8`; `lucent render`: 522 MiB).
#include <cstddef>

namespace lucent {

inline constexpr std::size_t kRetainedBlockBytes = std::size_t(32) << 20;  // glibc's upper limit

// Returns false where the policy is not available (non-glibc) or was refused; harmless either way.
bool retainLargeAllocations();

}  // namespace lucent
