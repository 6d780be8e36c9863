#pragma once
// Token buckets for submissions, one per client key (the bearer token, or the peer address when the
// server has no token). A bucket holds at most `burst` tokens and refills at `rate` per second; a
// request takes one token or is refused with the seconds until one is back (Retry-After).
#include <chrono>
#include <cstddef>
#include <mutex>
#include <optional>
#include <string>
#include <unordered_map>

namespace lucent::server {

struct RateLimit {
  double rate = 0;   // tokens per second; 0 = no limit
  double burst = 0;  // bucket size
  bool enabled() const { return rate > 0; }
};

// "off", "N/s" (burst = max(1, N)) or "N/s,B"; N may be fractional ("0.5/s,3"). nullopt: malformed.
std::optional<RateLimit> parseRateLimit(const std::string& spec);

class RateLimiter {
public:
  using Clock = std::chrono::steady_clock;
  explicit RateLimiter(RateLimit limit, std::size_t maxKeys = 100000) : limit_(limit), maxKeys_(maxKeys) {}

  // 0 = admitted; otherwise refused, with the whole seconds (>= 1) until a token is available.
  int acquire(const std::string& key, Clock::time_point now = Clock::now());
  bool enabled() const { return limit_.enabled(); }
  std::size_t keys() const;

private:
  struct Bucket {
    double tokens;
    Clock::time_point last;
  };
  void prune(Clock::time_point now);

  RateLimit limit_;
  std::size_t maxKeys_;
  mutable std::mutex mutex_;
  std::unordered_map<std::string, Bucket> buckets_;
};

}  // namespace lucent::server
