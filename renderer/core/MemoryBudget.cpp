#include "renderer/core/MemoryBudget.h"

#include <unistd.h>

#include <cctype>
#include <cmath>
#include <cstdio>
#include <fstream>

#include "renderer/core/Error.h"

namespace lucent {

bool MemoryBudget::tryCharge(std::uint64_t bytes) {
  std::uint64_t used = used_.load(std::memory_order_relaxed);
  do {
    if (limit_ > 0 && (bytes > limit_ || used > limit_ - bytes)) return false;
  } while (!used_.compare_exchange_weak(used, used + bytes, std::memory_order_relaxed));
  return true;
}

void MemoryBudget::charge(std::uint64_t bytes, std::string_view what) {
  if (tryCharge(bytes)) return;
  throw SceneError("", "over the memory budget: " + std::string(what) + " needs " + formatBytes(bytes) + " more, with " +
                           formatBytes(used()) + " already in use, past the job's budget of " + formatBytes(limit_) +
                           " (--max-job-memory)",
                   SceneError::Kind::OverMemoryBudget);
}

void MemoryBudget::release(std::uint64_t bytes) {
  std::uint64_t used = used_.load(std::memory_order_relaxed);
  while (!used_.compare_exchange_weak(used, used >= bytes ? used - bytes : 0, std::memory_order_relaxed)) {
  }
}

std::optional<std::uint64_t> parseByteSize(std::string_view text) {
  std::size_t i = 0;
  while (i < text.size() && (std::isdigit(static_cast<unsigned char>(text[i])) || text[i] == '.')) ++i;
  if (i == 0) return std::nullopt;
  const std::string number(text.substr(0, i));
  if (number.find('.') != number.rfind('.')) return std::nullopt;
  std::string unit;
  for (std::size_t k = i; k < text.size(); ++k)
    if (text[k] != ' ') unit += char(std::tolower(static_cast<unsigned char>(text[k])));
  double scale = 0;
  if (unit.empty() || unit == "b") scale = 1;
  else if (unit == "kib") scale = 1024.0;
  else if (unit == "mib") scale = 1024.0 * 1024;
  else if (unit == "gib") scale = 1024.0 * 1024 * 1024;
  else if (unit == "tib") scale = 1024.0 * 1024 * 1024 * 1024;
  else if (unit == "kb") scale = 1e3;
  else if (unit == "mb") scale = 1e6;
  else if (unit == "gb") scale = 1e9;
  else if (unit == "tb") scale = 1e12;
  else return std::nullopt;
  const double v = std::strtod(number.c_str(), nullptr) * scale;
  if (!(v >= 1.0) || v > 4.6e18) return std::nullopt;
  return static_cast<std::uint64_t>(std::llround(v));
}

std::string formatBytes(std::uint64_t bytes) {
  static const char* units[] = {"B", "KiB", "MiB", "GiB", "TiB"};
  double v = double(bytes);
  int u = 0;
  while (v >= 1024.0 && u < 4) v /= 1024.0, ++u;
  char buf[64];
  if (u == 0) std::snprintf(buf, sizeof buf, "%llu B", static_cast<unsigned long long>(bytes));
  else std::snprintf(buf, sizeof buf, "%.1f %s", v, units[u]);
  return buf;
}

std::uint64_t defaultJobMemoryBudget() {
  const long pages = ::sysconf(_SC_PHYS_PAGES), size = ::sysconf(_SC_PAGESIZE);
  std::uint64_t total = pages > 0 && size > 0 ? std::uint64_t(pages) * std::uint64_t(size) : (8ull << 30);
  // cgroup v2 (a container's memory limit), then v1.
  for (const char* file : {"/sys/fs/cgroup/memory.max", "/sys/fs/cgroup/memory/memory.limit_in_bytes"}) {
    std::ifstream in(file);
    std::uint64_t limit = 0;
    if (in >> limit && limit > 0 && limit < total) total = limit;
  }
  return total / 2;
}

}  // namespace lucent
