#include "server/jobs/Metrics.h"

#include <sstream>

namespace lucent::server {

void Metrics::countRequest(int status) {
  int cls = status / 100;
  requests_[(cls >= 1 && cls <= 5) ? cls - 1 : 5].fetch_add(1, std::memory_order_relaxed);
}

void Metrics::countTransition(JobState to) { transitions_[static_cast<int>(to)].fetch_add(1); }

void Metrics::observeRenderSeconds(double seconds) {
  std::lock_guard lock(histMutex_);
  std::size_t i = 0;
  while (i < kBuckets.size() && seconds > kBuckets[i]) ++i;
  ++hist_[i];
  histSum_ += seconds;
  ++histCount_;
}

std::string Metrics::render(const std::map<JobState, std::size_t>& states, std::size_t queued) const {
  std::ostringstream o;
  o << "# HELP lucent_jobs Jobs by state.\n# TYPE lucent_jobs gauge\n";
  for (const auto& [s, n] : states) o << "lucent_jobs{state=\"" << stateName(s) << "\"} " << n << "\n";
  o << "# HELP lucent_queue_length Jobs waiting for a worker.\n# TYPE lucent_queue_length gauge\n"
    << "lucent_queue_length " << queued << "\n";
  o << "# HELP lucent_job_transitions_total Job state transitions by target state.\n"
       "# TYPE lucent_job_transitions_total counter\n";
  for (int i = 0; i < 5; ++i)
    o << "lucent_job_transitions_total{state=\"" << stateName(static_cast<JobState>(i)) << "\"} "
      << transitions_[i].load() << "\n";
  o << "# HELP lucent_samples_total Pixel samples rendered.\n# TYPE lucent_samples_total counter\n"
    << "lucent_samples_total " << samples_.load() << "\n";
  o << "# HELP lucent_samples_per_second Pixel samples per second of the latest passes.\n"
       "# TYPE lucent_samples_per_second gauge\n"
    << "lucent_samples_per_second " << sampleRate_.load() << "\n";
  o << "# HELP lucent_sse_streams Open event streams.\n# TYPE lucent_sse_streams gauge\n"
    << "lucent_sse_streams " << sse_.load() << "\n";
  o << "# HELP lucent_http_requests_total HTTP requests by status class.\n"
       "# TYPE lucent_http_requests_total counter\n";
  static constexpr const char* classes[] = {"1xx", "2xx", "3xx", "4xx", "5xx", "other"};
  for (int i = 0; i < 6; ++i)
    o << "lucent_http_requests_total{code=\"" << classes[i] << "\"} " << requests_[i].load() << "\n";
  std::lock_guard lock(histMutex_);
  o << "# HELP lucent_render_seconds Render time of finished jobs.\n# TYPE lucent_render_seconds histogram\n";
  std::uint64_t cum = 0;
  for (std::size_t i = 0; i < kBuckets.size(); ++i) {
    cum += hist_[i];
    o << "lucent_render_seconds_bucket{le=\"" << kBuckets[i] << "\"} " << cum << "\n";
  }
  cum += hist_[kBuckets.size()];
  o << "lucent_render_seconds_bucket{le=\"+Inf\"} " << cum << "\n"
    << "lucent_render_seconds_sum " << histSum_ << "\n"
    << "lucent_render_seconds_count " << histCount_ << "\n";
  std::lock_guard collectorLock(collectorMutex_);
  if (collector_) collector_(o);
  return o.str();
}

}  // namespace lucent::server
