#include "server/http/RateLimiter.h"

#include <algorithm>
#include <cmath>
#include <cstdlib>

namespace lucent::server {

namespace {
std::optional<double> positive(const std::string& s) {
  if (s.empty()) return std::nullopt;
  char* end = nullptr;
  double v = std::strtod(s.c_str(), &end);
  if (end != s.c_str() + s.size() || !std::isfinite(v) || v <= 0 || v > 1e9) return std::nullopt;
  return v;
}
}  // namespace

std::optional<RateLimit> parseRateLimit(const std::string& spec) {
  if (spec == "off" || spec == "0") return RateLimit{};
  const auto slash = spec.find("/s");
  if (slash == std::string::npos) return std::nullopt;
  auto rate = positive(spec.substr(0, slash));
  if (!rate) return std::nullopt;
  std::string rest = spec.substr(slash + 2);
  double burst = std::max(1.0, std::floor(*rate));
  if (!rest.empty()) {
    if (rest[0] != ',') return std::nullopt;
    auto b = positive(rest.substr(1));
    if (!b || *b < 1) return std::nullopt;
    burst = std::floor(*b);
  }
  return RateLimit{*rate, burst};
}

std::size_t RateLimiter::keys() const {
  std::lock_guard lock(mutex_);
  return buckets_.size();
}

// Buckets that have refilled completely are the same as absent ones: dropping them bounds the table by
// the clients active in the last burst/rate seconds.
void RateLimiter::prune(Clock::time_point now) {
  const double full = limit_.burst / limit_.rate;
  for (auto it = buckets_.begin(); it != buckets_.end();) {
    if (std::chrono::duration<double>(now - it->second.last).count() >= full) it = buckets_.erase(it);
    else ++it;
  }
  // Still at the bound (a flood of distinct keys): start over rather than grow. Fails open for a moment,
  // never closed for clients that were not part of the flood.
  if (buckets_.size() >= maxKeys_) buckets_.clear();
}

int RateLimiter::acquire(const std::string& key, Clock::time_point now) {
  if (!limit_.enabled()) return 0;
  std::lock_guard lock(mutex_);
  auto it = buckets_.find(key);
  if (it == buckets_.end()) {
    if (buckets_.size() >= maxKeys_) prune(now);
    it = buckets_.emplace(key, Bucket{limit_.burst, now}).first;
  }
  Bucket& b = it->second;
  const double elapsed = std::chrono::duration<double>(now - b.last).count();
  b.tokens = std::min(limit_.burst, b.tokens + std::max(0.0, elapsed) * limit_.rate);
  b.last = now;
  if (b.tokens >= 1) {
    b.tokens -= 1;
    return 0;
  }
  return std::max(1, static_cast<int>(std::ceil((1 - b.tokens) / limit_.rate)));
}

}  // namespace lucent::server
