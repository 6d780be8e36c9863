#pragma once
// Whether this process can write where it keeps things, and what it does while it cannot (issue 27;
// the policy is in docs/api.md, "Storage failures"). Every write path reports here: the job database
// (SQLite commits), the final images and checkpoints under --data, the farm's spool, the blob store
// (BlobStoreOptions::on_write_failure). /healthz answers 503 while an area fails, /metrics has the
// lucent_storage_* series, and the log says it once per change of state (storage_failing,
// storage_recovered), never once per failed write.
//
// The policy for jobs: a job is `done` only when every image it advertises is stored and readable.
// A job whose images (or spool files) cannot be written returns to `queued` with the coded error
// (`disk_full` or `io_error`) and is retried once space is back; nothing accepted is lost. While an
// area that jobs need fails, workers start no new job but one trial at a time: after a backoff (2 s,
// doubling to 60 s), or at once when the free space of the folder has grown by 1 MiB or more.
//
// An area recovers when a write of its own succeeds, or (all but the database, which its queue probes
// with a real commit) when a probe thread's small write in the folder succeeds once there is evidence
// that it would: the free space grew by 1 MiB since the last failure, or the failure was no `disk_full`.
// Without that, an area whose writers are idle (no checkpoint due, no upload) would read failing forever.
#include <chrono>
#include <condition_variable>
#include <cstdint>
#include <filesystem>
#include <functional>
#include <mutex>
#include <ostream>
#include <stdexcept>
#include <string>
#include <string_view>
#include <thread>

#include "server/api/Api.h"

namespace lucent::server {

enum class StorageArea { Database, Images, Checkpoints, Spool, Blobs };
inline constexpr int kStorageAreas = 5;
std::string_view storageAreaName(StorageArea a);  // "database" | "images" | "checkpoints" | "spool" | "blobs"

// The API's code of a failed write by its errno: "disk_full" (ENOSPC, EDQUOT), else "io_error".
std::string_view storageErrorCode(int error);

// A write that failed for want of storage, with its code: what the queue throws for a failed SQLite
// commit (SQLITE_FULL -> disk_full, SQLITE_IOERR -> io_error). The API answers 507 with the code.
class StorageFailure : public std::runtime_error {
public:
  StorageFailure(StorageArea area, std::string code, const std::string& message)
      : std::runtime_error(message), area_(area), code_(std::move(code)) {}
  StorageArea area() const { return area_; }
  const std::string& code() const { return code_; }

private:
  StorageArea area_;
  std::string code_;
};

struct StorageHealthOptions {
  std::filesystem::path root;  // the folder whose free space tells that space is back (--data)
  std::chrono::milliseconds first_backoff{2000};
  std::chrono::milliseconds max_backoff{60000};
  std::uint64_t space_growth = 1u << 20;  // free bytes grown by this much: try at once
  // Free bytes of `root` (tests replace it); default statvfs.
  std::function<std::uint64_t(const std::filesystem::path&)> free_bytes;
  // The probe thread (0: none): how often it looks while an area fails, and its write's size.
  std::chrono::milliseconds probe_interval{1000};
  std::size_t probe_bytes = 64u << 10;
};

class StorageHealth {
public:
  explicit StorageHealth(Logger& log, StorageHealthOptions options = {});
  ~StorageHealth();
  StorageHealth(const StorageHealth&) = delete;
  StorageHealth& operator=(const StorageHealth&) = delete;

  // A write in `area` failed (`code`: disk_full | io_error). Thread-safe; never throws.
  void failed(StorageArea area, std::string_view code, const std::string& message) noexcept;
  // A write in `area` succeeded: the area is healthy again (logged if it was failing).
  void succeeded(StorageArea area) noexcept;
  bool ok() const;
  bool failing(StorageArea area) const;

  // The worker gate: true when a worker may start a job now. While images or the spool fail, one
  // trial at a time passes (`trial` set), after the backoff or once free space grew; its worker calls
  // trialEnded() when it is over, `tried` false when it found no job to try. A success in the area
  // (succeeded()) reopens the gate for everyone; a trial that ends with the area still failing doubles
  // the backoff.
  bool admit(bool& trial);
  void trialEnded(bool tried);

  // /healthz body: {"status": "ok"} or {"status": "storage_failing", "storage": [{"area", "code",
  // "error", "failing_seconds", "failures"}...]}.
  std::string healthJson() const;
  // The lucent_storage_* series (Prometheus text).
  void renderMetrics(std::ostream& out) const;

private:
  struct Area {
    bool failing = false;
    std::string code, message;
    std::chrono::steady_clock::time_point since;
    std::uint64_t failures = 0;        // while failing (the current episode)
    std::uint64_t failures_total[2] = {0, 0};  // disk_full, io_error: ever
  };
  bool gating() const;  // an area that jobs need fails (mutex held)
  std::uint64_t freeBytes() const;
  void probeLoop();
  bool probeWrite() const;  // writes, fsyncs and removes <root>/.storage-probe

  Logger& log_;
  StorageHealthOptions options_;
  mutable std::mutex mutex_;
  Area areas_[kStorageAreas];
  bool trial_ = false;
  std::chrono::milliseconds backoff_{0};
  std::chrono::steady_clock::time_point nextTrial_{};
  std::uint64_t freeAtFailure_ = 0;
  std::condition_variable probeWake_;
  bool stopping_ = false;
  std::thread prober_;
};

}  // namespace lucent::server
