#include "server/jobs/StorageHealth.h"

#include <fcntl.h>
#include <sys/statvfs.h>
#include <unistd.h>

#include <algorithm>
#include <cerrno>
#include <nlohmann/json.hpp>
#include <vector>

namespace lucent::server {
using Clock = std::chrono::steady_clock;

std::string_view storageAreaName(StorageArea a) {
  switch (a) {
    case StorageArea::Database: return "database";
    case StorageArea::Images: return "images";
    case StorageArea::Checkpoints: return "checkpoints";
    case StorageArea::Spool: return "spool";
    case StorageArea::Blobs: return "blobs";
  }
  return "unknown";
}

std::string_view storageErrorCode(int error) {
  return error == ENOSPC || error == EDQUOT ? "disk_full" : "io_error";
}

StorageHealth::StorageHealth(Logger& log, StorageHealthOptions options) : log_(log), options_(std::move(options)) {
  backoff_ = options_.first_backoff;
  if (!options_.root.empty() && options_.probe_interval.count() > 0) prober_ = std::thread([this] { probeLoop(); });
}

StorageHealth::~StorageHealth() {
  {
    std::lock_guard lock(mutex_);
    stopping_ = true;
  }
  probeWake_.notify_all();
  if (prober_.joinable()) prober_.join();
}

bool StorageHealth::probeWrite() const {
  const std::filesystem::path path = options_.root / ".storage-probe";
  const int fd = ::open(path.c_str(), O_WRONLY | O_CREAT | O_TRUNC | O_CLOEXEC, 0600);
  if (fd < 0) return false;
  const std::string bytes(options_.probe_bytes, '\0');
  std::size_t done = 0;
  bool ok = true;
  while (ok && done < bytes.size()) {
    const ssize_t n = ::write(fd, bytes.data() + done, bytes.size() - done);
    if (n < 0 && errno == EINTR) continue;
    ok = n > 0;
    if (ok) done += std::size_t(n);
  }
  ok = ok && ::fsync(fd) == 0;
  ::close(fd);
  ::unlink(path.c_str());
  return ok;
}

void StorageHealth::probeLoop() {
  std::unique_lock lock(mutex_);
  while (!stopping_) {
    probeWake_.wait_for(lock, options_.probe_interval, [&] { return stopping_; });
    if (stopping_) break;
    bool any = false;
    for (int i = 0; i < kStorageAreas; ++i) any = any || (areas_[i].failing && StorageArea(i) != StorageArea::Database);
    if (!any) continue;
    const std::uint64_t freeAt = freeAtFailure_;
    lock.unlock();
    const std::uint64_t freeNow = freeBytes();
    const bool grew = freeNow >= freeAt + options_.space_growth;
    std::vector<StorageArea> candidates;
    {
      std::lock_guard l(mutex_);
      for (int i = 0; i < kStorageAreas; ++i)
        if (areas_[i].failing && StorageArea(i) != StorageArea::Database && (grew || areas_[i].code != "disk_full"))
          candidates.push_back(StorageArea(i));
    }
    if (!candidates.empty() && probeWrite())
      for (StorageArea a : candidates) succeeded(a);
    lock.lock();
  }
}

std::uint64_t StorageHealth::freeBytes() const {
  if (options_.free_bytes) return options_.free_bytes(options_.root);
  if (options_.root.empty()) return 0;
  struct statvfs st {};
  if (::statvfs(options_.root.c_str(), &st) != 0) return 0;
  return std::uint64_t(st.f_bavail) * std::uint64_t(st.f_frsize);
}

bool StorageHealth::gating() const {
  return areas_[int(StorageArea::Images)].failing || areas_[int(StorageArea::Spool)].failing;
}

void StorageHealth::failed(StorageArea area, std::string_view code, const std::string& message) noexcept {
  try {
    const std::uint64_t freeNow = freeBytes();  // outside the lock: a system call
    bool log = false;
    {
      std::lock_guard lock(mutex_);
      Area& a = areas_[int(area)];
      const bool wasGating = gating();
      ++a.failures_total[code == "disk_full" ? 0 : 1];
      if (!a.failing || a.code != code) {
        if (!a.failing) {
          a.since = Clock::now();
          a.failures = 0;
        }
        a.failing = true;
        a.code = std::string(code);
        log = true;
      }
      a.message = message;
      ++a.failures;
      freeAtFailure_ = freeNow;
      if (!wasGating && gating()) {
        backoff_ = options_.first_backoff;
        nextTrial_ = Clock::now() + backoff_;
      }
    }
    if (log)
      log_.log(LogLevel::Warn, "storage_failing",
               {{"area", std::string(storageAreaName(area))}, {"code", std::string(code)}, {"error", message}},
               {{"free_bytes", double(freeNow)}});
  } catch (...) {
    // Reporting must never turn a failed write into a second failure.
  }
}

void StorageHealth::succeeded(StorageArea area) noexcept {
  double seconds = 0, failures = 0;
  {
    std::lock_guard lock(mutex_);
    Area& a = areas_[int(area)];
    if (!a.failing) return;
    a.failing = false;
    seconds = std::chrono::duration<double>(Clock::now() - a.since).count();
    failures = double(a.failures);
    if (!gating()) backoff_ = options_.first_backoff;
  }
  try {
    log_.log(LogLevel::Info, "storage_recovered", {{"area", std::string(storageAreaName(area))}},
             {{"failing_seconds", seconds}, {"failures", failures}});
  } catch (...) {
  }
}

bool StorageHealth::ok() const {
  std::lock_guard lock(mutex_);
  for (const Area& a : areas_)
    if (a.failing) return false;
  return true;
}

bool StorageHealth::failing(StorageArea area) const {
  std::lock_guard lock(mutex_);
  return areas_[int(area)].failing;
}

bool StorageHealth::admit(bool& trial) {
  trial = false;
  {
    std::lock_guard lock(mutex_);
    if (!gating()) return true;
    if (trial_) return false;
    if (Clock::now() >= nextTrial_) {
      trial_ = trial = true;
      return true;
    }
  }
  const std::uint64_t freeNow = freeBytes();
  std::lock_guard lock(mutex_);
  if (!gating()) return true;
  if (trial_ || freeNow < freeAtFailure_ + options_.space_growth) return false;
  trial_ = trial = true;
  return true;
}

void StorageHealth::trialEnded(bool tried) {
  std::lock_guard lock(mutex_);
  trial_ = false;
  if (!gating()) return;
  if (tried) backoff_ = std::min(options_.max_backoff, 2 * backoff_);
  nextTrial_ = Clock::now() + (tried ? backoff_ : std::chrono::milliseconds(0));
}

std::string StorageHealth::healthJson() const {
  nlohmann::json areas = nlohmann::json::array();
  {
    std::lock_guard lock(mutex_);
    const auto now = Clock::now();
    for (int i = 0; i < kStorageAreas; ++i) {
      const Area& a = areas_[i];
      if (!a.failing) continue;
      areas.push_back({{"area", std::string(storageAreaName(StorageArea(i)))},
                       {"code", a.code},
                       {"error", a.message},
                       {"failing_seconds", std::chrono::duration<double>(now - a.since).count()},
                       {"failures", a.failures}});
    }
  }
  if (areas.empty()) return R"({"status":"ok"})";
  return nlohmann::json{{"status", "storage_failing"}, {"storage", areas}}.dump(
      -1, ' ', false, nlohmann::json::error_handler_t::replace);
}

void StorageHealth::renderMetrics(std::ostream& o) const {
  std::lock_guard lock(mutex_);
  bool any = false;
  for (const Area& a : areas_) any = any || a.failing;
  o << "# HELP lucent_storage_ok 1 while every write succeeds, 0 while an area fails (see /healthz).\n"
       "# TYPE lucent_storage_ok gauge\nlucent_storage_ok "
    << (any ? 0 : 1) << "\n";
  o << "# HELP lucent_storage_failing 1 while writes of this area fail.\n# TYPE lucent_storage_failing gauge\n";
  for (int i = 0; i < kStorageAreas; ++i)
    o << "lucent_storage_failing{area=\"" << storageAreaName(StorageArea(i)) << "\"} " << (areas_[i].failing ? 1 : 0)
      << "\n";
  o << "# HELP lucent_storage_write_failures_total Failed writes by area and code.\n"
       "# TYPE lucent_storage_write_failures_total counter\n";
  for (int i = 0; i < kStorageAreas; ++i)
    for (int c = 0; c < 2; ++c)
      o << "lucent_storage_write_failures_total{area=\"" << storageAreaName(StorageArea(i)) << "\",code=\""
        << (c == 0 ? "disk_full" : "io_error") << "\"} " << areas_[i].failures_total[c] << "\n";
}

}  // namespace lucent::server
