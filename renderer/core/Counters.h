#pragma once
// Named work counters. Kernels count into a thread-local Counters and merge once per tile, so counting
// costs no atomics per sample. Every name here appears in --stats and the job status.
#include <array>
#include <cstdint>
#include <string_view>

namespace lucent {

#define LUCENT_COUNTERS(X)      \
  X(camera_rays)                \
  X(shadow_rays)                \
  X(bounce_rays)                \
  X(nan_samples)                \
  X(samples)                    \
  X(specular_events)            \
  X(refraction_events)          \
  X(glossy_events)              \
  X(clearcoat_events)           \
  X(light_samples)              \
  X(texture_samples)            \
  X(fragments)                  \
  X(triangles_rasterized)       \
  X(triangles_clipped)          \
  X(triangles_culled)           \
  X(shadow_map_passes)          \
  X(shadow_map_lookups)         \
  X(degenerate_primitives)      \
  X(escaped_rays)               \
  X(russian_roulette_kills)

struct Counters {
  enum Id : int {
#define LUCENT_COUNTER_ENUM(name) name,
    LUCENT_COUNTERS(LUCENT_COUNTER_ENUM)
#undef LUCENT_COUNTER_ENUM
        kCount
  };
  std::array<std::uint64_t, kCount> v{};

  void add(Id id, std::uint64_t n = 1) { v[id] += n; }
  std::uint64_t operator[](Id id) const { return v[id]; }
  Counters& operator+=(const Counters& o) {
    for (int i = 0; i < kCount; ++i) v[i] += o.v[i];
    return *this;
  }
  static std::string_view name(int id) {
    static constexpr std::string_view names[] = {
#define LUCENT_COUNTER_NAME(name) #name,
        LUCENT_COUNTERS(LUCENT_COUNTER_NAME)
#undef LUCENT_COUNTER_NAME
    };
    return names[id];
  }
};

}  // namespace lucent
