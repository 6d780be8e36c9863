#pragma once
// The memory one job may use (lucentd --max-job-memory, lucent render --max-job-memory; issue 27).
// Checked twice: before anything is loaded, against the job's estimate (render/MemoryEstimate.h), and
// while it loads, by charging every large buffer to a MemoryBudget before it is allocated (films,
// texels, the BVH through Embree's memory monitor). A charge past the limit throws SceneError of kind
// OverMemoryBudget (HTTP 422 over_memory_budget, CLI exit 2): a file whose header lied, or that changed
// after the estimate, stops at the budget and fails its job; nothing else is disturbed.
#include <atomic>
#include <cstdint>
#include <optional>
#include <string>
#include <string_view>

namespace lucent {

class MemoryBudget {
public:
  explicit MemoryBudget(std::uint64_t limit = 0) : limit_(limit) {}  // 0: no limit (only counted)
  MemoryBudget(const MemoryBudget&) = delete;
  MemoryBudget& operator=(const MemoryBudget&) = delete;

  // Adds `bytes` for `what` ("texture wood.png", "film", "BVH"); throws SceneError(OverMemoryBudget)
  // naming both figures, charging nothing, when the total would pass the limit. Thread-safe.
  void charge(std::uint64_t bytes, std::string_view what);
  // The same without throwing: false (nothing charged) past the limit.
  bool tryCharge(std::uint64_t bytes);
  void release(std::uint64_t bytes);
  std::uint64_t used() const { return used_.load(std::memory_order_relaxed); }
  std::uint64_t limit() const { return limit_; }

private:
  std::uint64_t limit_;
  std::atomic<std::uint64_t> used_{0};
};

// "1073741824", "512MiB", "1GiB", "1.5 GiB", "64KiB", "2TiB" (binary units; also KB/MB/GB/TB as powers
// of 1000). nullopt for anything else, zero or more than 2^62.
std::optional<std::uint64_t> parseByteSize(std::string_view text);
// 1.5 GiB, 22.4 MiB, 512 B: for messages.
std::string formatBytes(std::uint64_t bytes);
// Half of this machine's memory, or of the cgroup's limit when that is lower (a container): the
// default budget of one job.
std::uint64_t defaultJobMemoryBudget();

}  // namespace lucent
