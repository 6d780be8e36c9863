#pragma once
// The content-addressed blob store (issue 26): files named by the SHA-256 of their bytes, under one
// folder. It knows bytes, not jobs or scenes: the job layer decides what is referenced (BlobCollector),
// the HTTP layer what a request may send.
//
// Layout under the root: sha256/<first 2 hex>/<64 hex> holds the blobs, tmp/ the uploads in progress
// (the same file system, so the final rename is atomic). An upload is hashed while it is written to its
// temporary file, fsync'ed, and renamed to its name only once its digest is the one claimed; the folder
// is fsync'ed after the rename. A reader therefore never sees a half-written or a wrong blob, also after
// kill -9 mid-upload: the constructor removes whatever tmp/ holds.
//
// Every failure to store is a StorageFull (quota, or the disk: ENOSPC, EDQUOT, EIO, ...), counted in
// BlobStoreStats and reported to BlobStoreOptions::on_write_failure, and nothing of it stays on disk.
#include <atomic>
#include <cstdint>
#include <filesystem>
#include <functional>
#include <memory>
#include <mutex>
#include <optional>
#include <stdexcept>
#include <string>
#include <string_view>
#include <vector>

namespace lucent::server {

// 64 lowercase hex digits: the only spelling of a digest the store accepts (and names files by).
bool isBlobDigest(std::string_view s);

// The store cannot take these bytes: over its quota, or the file system refused a write, fsync or
// rename. The HTTP layer answers 507 insufficient_storage.
class StorageFull : public std::runtime_error {
public:
  enum class Reason { Quota, NoSpace, Io };
  StorageFull(Reason reason, int error, const std::string& message)
      : std::runtime_error(message), reason_(reason), error_(error) {}
  Reason reason() const { return reason_; }
  int errorNumber() const { return error_; }  // errno of the failed call; 0 for the quota

private:
  Reason reason_;
  int error_;
};
std::string_view storageFullReasonName(StorageFull::Reason r);  // "quota" | "no_space" | "io"

// More bytes than the per-blob limit or than the upload declared (413).
class BlobTooLarge : public std::runtime_error {
public:
  BlobTooLarge(std::uint64_t limit, const std::string& message) : std::runtime_error(message), limit_(limit) {}
  std::uint64_t limit() const { return limit_; }

private:
  std::uint64_t limit_;
};

// The bytes do not hash to the claimed digest, or their count is not the declared one (422). Nothing
// was stored.
class DigestMismatch : public std::runtime_error {
public:
  DigestMismatch(std::string actual, const std::string& message)
      : std::runtime_error(message), actual_(std::move(actual)) {}
  const std::string& actual() const { return actual_; }  // the bytes' digest ("" when the size was wrong)

private:
  std::string actual_;
};

struct BlobStoreOptions {
  std::filesystem::path root;
  std::uint64_t max_store_bytes = 0;              // sum of all blobs (and uploads in flight); 0 = no quota
  std::uint64_t max_blob_bytes = 256ull << 20;    // one blob
  // Called (on the failing thread, before the StorageFull is thrown) for every failure of the disk
  // (not the quota): issue 27's storage health hooks here. Must not throw.
  std::function<void(const StorageFull&)> on_write_failure;
  // Called after every blob stored durably (the disk took a write again: the storage health's
  // recovery). Must not throw.
  std::function<void()> on_write_success;
};

struct BlobStoreStats {
  std::atomic<std::uint64_t> bytes_received{0};     // upload bytes handed to Upload::write (dropped ones too)
  std::atomic<std::uint64_t> stored{0};             // uploads that stored a new blob
  std::atomic<std::uint64_t> already_stored{0};     // uploads of a blob the store had
  std::atomic<std::uint64_t> mismatches{0};         // DigestMismatch
  std::atomic<std::uint64_t> quota_refusals{0};     // StorageFull(Quota)
  std::atomic<std::uint64_t> write_failures{0};     // StorageFull(NoSpace | Io): the disk refused
  std::atomic<std::uint64_t> collected{0};          // blobs removed by collect() and remove()
};

struct BlobInfo {
  std::string digest;
  std::uint64_t size = 0;
  std::filesystem::file_time_type mtime;  // the last upload or touch()
};

class BlobStore {
public:
  // Creates the folders, removes every temporary file left by an earlier process, sums what is stored.
  explicit BlobStore(BlobStoreOptions options);
  ~BlobStore();
  BlobStore(const BlobStore&) = delete;
  BlobStore& operator=(const BlobStore&) = delete;

  class Upload;
  enum class Outcome { Stored, AlreadyStored };
  struct Result {
    std::string digest;
    std::uint64_t size = 0;
    Outcome outcome = Outcome::Stored;
  };

  // Starts an upload of the blob `digest` (nullopt: a blob whose digest its bytes will tell) of
  // `size` bytes when the size is known up front (else the limits are checked as bytes arrive).
  // Checked before any byte: the per-blob limit (BlobTooLarge), the quota (StorageFull), and for a
  // blob already stored, that `size` is its size (DigestMismatch). Throws std::invalid_argument for a
  // malformed digest.
  std::unique_ptr<Upload> begin(const std::optional<std::string>& digest, std::optional<std::uint64_t> size);

  // The stored blob's path; nullopt when it is not stored. Valid until the blob is collected.
  std::optional<std::filesystem::path> path(std::string_view digest) const;
  bool contains(std::string_view digest) const { return path(digest).has_value(); }
  std::optional<std::uint64_t> size(std::string_view digest) const;
  // Restarts the blob's age for collect() (it was asked for or used); false when it is not stored.
  bool touch(std::string_view digest) const;
  // The digests of `digests` that are not stored, in their order, each once; the stored ones are
  // touched (a client that asked is about to name them in a job).
  std::vector<std::string> missing(const std::vector<std::string>& digests) const;
  // Every stored blob (a directory scan: for start-up and sweeps, not for requests).
  std::vector<BlobInfo> list() const;

  // Removes every blob for which keep() is false and whose last upload or touch is older than
  // `cutoff`. Returns the blobs and bytes removed.
  struct Collected {
    std::size_t blobs = 0;
    std::uint64_t bytes = 0;
  };
  Collected collect(const std::function<bool(std::string_view digest)>& keep, std::filesystem::file_time_type cutoff);
  bool remove(std::string_view digest);  // a cache's eviction; false if it was not stored

  std::uint64_t bytes() const;       // stored
  std::uint64_t reserved() const;    // held by uploads in flight (against the quota)
  std::size_t count() const;
  const BlobStoreStats& stats() const { return stats_; }
  // An upload refused over the quota before it began (the HTTP layer answers 507 from the header).
  void countQuotaRefusal() const { ++stats_.quota_refusals; }
  const BlobStoreOptions& options() const { return options_; }

private:
  friend class Upload;
  std::filesystem::path blobPath(std::string_view digest) const;
  // Reserves `n` more bytes of the quota for an upload; throws StorageFull(Quota) past it.
  void reserve(std::uint64_t n);
  bool tryReserve(std::uint64_t n);  // reserve() that neither throws nor counts a refusal
  void unreserve(std::uint64_t n);
  bool erase(std::string_view digest);  // remove() without counting it as collected
  [[noreturn]] void failWrite(int error, const std::string& what);

  BlobStoreOptions options_;
  mutable BlobStoreStats stats_;
  mutable std::mutex mutex_;  // the totals, and commit's check-then-rename against a twin upload
  std::uint64_t bytes_ = 0, reserved_ = 0;
  std::size_t count_ = 0;
};

// One upload: write() the bytes as they arrive, then commit(). Destroyed without a commit (the peer
// went away, a limit was hit, an exception), it removes its temporary file and gives its reservation
// back.
class BlobStore::Upload {
public:
  ~Upload();
  Upload(const Upload&) = delete;
  Upload& operator=(const Upload&) = delete;

  // Hashes and writes the bytes (in pieces of 1 MiB). Throws BlobTooLarge past the per-blob limit or
  // the declared size, StorageFull when the quota or the disk refuses.
  void write(const char* data, std::size_t len);
  // Verifies the size and digest, fsyncs, renames into place. Throws DigestMismatch (nothing stored),
  // StorageFull.
  Result commit();
  // The blob was stored before this upload began: write() counts and drops the bytes, commit() says so.
  bool alreadyStored() const { return existing_; }
  std::uint64_t received() const { return received_; }

private:
  friend class BlobStore;
  Upload(BlobStore& store, std::optional<std::string> digest, std::optional<std::uint64_t> size, bool existing);
  void flush();
  void discard();

  BlobStore& store_;
  std::optional<std::string> digest_;
  std::optional<std::uint64_t> declared_;
  bool existing_;
  bool done_ = false;
  int fd_ = -1;
  std::filesystem::path tmp_;
  struct Hash;
  std::unique_ptr<Hash> hash_;
  std::vector<char> buffer_;
  std::uint64_t received_ = 0, reservedHere_ = 0, written_ = 0, synced_ = 0;
};

}  // namespace lucent::server
