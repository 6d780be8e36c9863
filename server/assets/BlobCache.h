#pragma once
// A bounded local copy of a remote blob store: a farm worker's (issue 26: the farm needs no shared
// disk for assets). Blobs a job needs are fetched from a BlobSource (the API over HTTP) through the
// same streamed, hash-verified upload as the store's own, held while a Lease names them (the job's
// renderer lives), and evicted least recently used when the bound needs room. A blob a lease holds is
// never evicted; when the held blobs alone would exceed the bound, acquire() refuses (CacheFull).
#include <condition_variable>
#include <cstdint>
#include <filesystem>
#include <functional>
#include <map>
#include <memory>
#include <mutex>
#include <optional>
#include <set>
#include <stdexcept>
#include <string>
#include <vector>

#include "server/assets/BlobStore.h"

namespace lucent::server {

// The source has no blob with this digest (HTTP 404): a job naming it can never render here.
class BlobNotFound : public std::runtime_error {
public:
  explicit BlobNotFound(std::string digest)
      : std::runtime_error("the blob " + digest + " is not stored at the source"), digest_(std::move(digest)) {}
  const std::string& digest() const { return digest_; }

private:
  std::string digest_;
};

// The blobs one lease needs do not fit in the cache's bound beside the blobs other leases hold.
class CacheFull : public std::runtime_error {
public:
  using std::runtime_error::runtime_error;
};

// Where a cache gets the blobs it lacks. fetch() calls `size` once with the byte count when the source
// states it before the bytes, then `data` with the bytes in pieces. Throws BlobNotFound, or any other
// exception for a failure that a later try may not meet (source unreachable, transfer cut).
class BlobSource {
public:
  virtual ~BlobSource() = default;
  virtual void fetch(const std::string& digest, const std::function<void(std::uint64_t)>& size,
                     const std::function<void(const char*, std::size_t)>& data) = 0;
};

struct BlobCacheStats {
  std::atomic<std::uint64_t> hits{0};           // digests a lease found local
  std::atomic<std::uint64_t> fetched{0};        // blobs fetched and verified
  std::atomic<std::uint64_t> fetched_bytes{0};
  std::atomic<std::uint64_t> evicted{0};
  std::atomic<std::uint64_t> failures{0};       // fetches that failed (not found, transfer, mismatch)
};

class BlobCache {
public:
  // `root`: the cache's folder (a BlobStore); `max_bytes`: its bound; `max_blob_bytes`: one blob.
  BlobCache(std::filesystem::path root, std::uint64_t max_bytes, std::uint64_t max_blob_bytes, BlobSource& source);
  ~BlobCache();

  // Holds blobs local until destroyed (from any thread).
  class Lease {
  public:
    ~Lease();
    Lease(const Lease&) = delete;
    Lease& operator=(const Lease&) = delete;
    // The local file of a digest the lease holds; nullopt for one it does not name.
    std::optional<std::filesystem::path> path(std::string_view digest) const;

  private:
    friend class BlobCache;
    Lease(BlobCache& cache, std::vector<std::string> digests) : cache_(cache), digests_(std::move(digests)) {}
    BlobCache& cache_;
    std::vector<std::string> digests_;  // distinct
  };

  // Every digest local and held: fetches the missing ones (one fetch per digest at a time, whoever asks),
  // evicting unheld blobs, least recently used first, to stay within the bound. Throws BlobNotFound,
  // CacheFull, DigestMismatch (the source sent other bytes), or the source's own failure; nothing is
  // held then.
  std::shared_ptr<Lease> acquire(const std::vector<std::string>& digests);

  const BlobStore& store() const { return store_; }
  const BlobCacheStats& stats() const { return stats_; }
  std::uint64_t maxBytes() const { return max_bytes_; }

private:
  struct Entry {
    std::uint64_t size = 0;
    std::uint64_t last_use = 0;
    int holds = 0;
    bool stored = false;
  };
  void release(const std::vector<std::string>& digests);
  void fetch(const std::string& digest);
  // Evicts unheld blobs, least recently used first, until `size` more bytes fit. Caller holds mutex_.
  void makeRoom(std::uint64_t size);

  BlobStore store_;
  std::uint64_t max_bytes_;
  BlobSource& source_;
  BlobCacheStats stats_;
  std::mutex mutex_;
  std::condition_variable fetched_;
  std::map<std::string, Entry, std::less<>> entries_;
  std::set<std::string, std::less<>> fetching_;
  std::uint64_t clock_ = 0;
};

}  // namespace lucent::server
