#pragma once
// The denoisers' hot loops are plain loops the compiler vectorises; on x86-64 each is also compiled
// for x86-64-v3 (AVX2 + FMA: 8 floats a vector instead of SSE2's 4, and fused multiply-adds) and the
// loader picks the clone the CPU runs (GCC target_clones, an ifunc), so one binary runs everywhere.
#if defined(__x86_64__) && defined(__GNUC__) && !defined(__clang__)
#define LUCENT_DENOISE_CLONES __attribute__((target_clones("arch=x86-64-v3", "default")))
#else
#define LUCENT_DENOISE_CLONES
#endif
