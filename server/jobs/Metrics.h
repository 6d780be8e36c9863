#pragma once
// Process-wide counters for GET /metrics (Prometheus text format). Owned by main and passed by
// reference: no globals. Lock-free on the hot paths (atomics); the histogram takes a mutex per job.
#include <array>
#include <atomic>
#include <cstdint>
#include <functional>
#include <map>
#include <mutex>
#include <ostream>
#include <string>

#include "server/api/Api.h"

namespace lucent::server {

class Metrics {
public:
  void countRequest(int status);
  void addSamples(std::uint64_t samples) { samples_.fetch_add(samples, std::memory_order_relaxed); }
  void setSampleRate(double perSecond) { sampleRate_.store(perSecond, std::memory_order_relaxed); }
  void observeRenderSeconds(double seconds);
  void countTransition(JobState to);
  void sseOpened() { sse_.fetch_add(1); }
  void sseClosed() { sse_.fetch_sub(1); }

  // More series from another layer (the HTTP connection counters), appended to every render; nullptr
  // removes it.
  void setCollector(std::function<void(std::ostream&)> collector) {
    std::lock_guard lock(collectorMutex_);
    collector_ = std::move(collector);
  }

  // `states`: current jobs by state; `queued`: queue length (from the queue).
  std::string render(const std::map<JobState, std::size_t>& states, std::size_t queued) const;

private:
  static constexpr std::array<double, 10> kBuckets = {0.1, 0.25, 0.5, 1, 2.5, 5, 10, 30, 60, 300};
  std::array<std::atomic<std::uint64_t>, 6> requests_{};  // 1xx..5xx, other
  std::atomic<std::uint64_t> samples_{0};
  std::atomic<double> sampleRate_{0};
  std::atomic<int> sse_{0};
  std::array<std::atomic<std::uint64_t>, 5> transitions_{};
  mutable std::mutex histMutex_;
  std::array<std::uint64_t, kBuckets.size() + 1> hist_{};
  double histSum_ = 0;
  std::uint64_t histCount_ = 0;
  mutable std::mutex collectorMutex_;
  std::function<void(std::ostream&)> collector_;
};

}  // namespace lucent::server
