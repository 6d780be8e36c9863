#include "server/assets/BlobCache.h"

#include <algorithm>

namespace lucent::server {

BlobCache::BlobCache(std::filesystem::path root, std::uint64_t max_bytes, std::uint64_t max_blob_bytes,
                     BlobSource& source)
    : store_(BlobStoreOptions{std::move(root), max_bytes, max_blob_bytes, {}}), max_bytes_(max_bytes),
      source_(source) {
  // What an earlier process fetched stays usable; its order of use is its files' modification times
  // (a blob is touched at every use).
  std::vector<BlobInfo> blobs = store_.list();
  std::sort(blobs.begin(), blobs.end(), [](const BlobInfo& a, const BlobInfo& b) { return a.mtime < b.mtime; });
  for (const BlobInfo& b : blobs) entries_[b.digest] = Entry{b.size, ++clock_, 0, true};
}

BlobCache::~BlobCache() = default;

BlobCache::Lease::~Lease() { cache_.release(digests_); }

std::optional<std::filesystem::path> BlobCache::Lease::path(std::string_view digest) const {
  if (std::find(digests_.begin(), digests_.end(), digest) == digests_.end()) return std::nullopt;
  return cache_.store_.path(digest);
}

std::shared_ptr<BlobCache::Lease> BlobCache::acquire(const std::vector<std::string>& digests) {
  std::vector<std::string> distinct;
  for (const std::string& d : digests) {
    if (!isBlobDigest(d)) throw std::invalid_argument("not a blob digest: " + d);
    if (std::find(distinct.begin(), distinct.end(), d) == distinct.end()) distinct.push_back(d);
  }
  // Held first, so nothing this lease has found can be evicted by another one making room.
  std::vector<std::string> absent;
  {
    std::lock_guard lock(mutex_);
    for (const std::string& d : distinct) {
      Entry& e = entries_[d];
      ++e.holds;
      e.last_use = ++clock_;
      if (e.stored && store_.contains(d)) ++stats_.hits;
      else absent.push_back(d);
    }
  }
  std::shared_ptr<Lease> lease(new Lease(*this, distinct));  // from here on the holds go with the lease
  for (const std::string& d : absent) fetch(d);
  for (const std::string& d : distinct) store_.touch(d);
  return lease;
}

void BlobCache::release(const std::vector<std::string>& digests) {
  std::lock_guard lock(mutex_);
  for (const std::string& d : digests) {
    auto it = entries_.find(d);
    if (it == entries_.end()) continue;
    if (--it->second.holds <= 0 && !it->second.stored) entries_.erase(it);  // a fetch that failed
  }
}

void BlobCache::makeRoom(std::uint64_t size) {
  if (size > max_bytes_)
    throw CacheFull("a blob of " + std::to_string(size) + " bytes exceeds the blob cache's bound of " +
                    std::to_string(max_bytes_) + " bytes");
  while (store_.bytes() + store_.reserved() + size > max_bytes_) {
    auto victim = entries_.end();
    for (auto it = entries_.begin(); it != entries_.end(); ++it)
      if (it->second.stored && it->second.holds == 0 && (victim == entries_.end() || it->second.last_use < victim->second.last_use))
        victim = it;
    if (victim == entries_.end())
      throw CacheFull("the blob cache's bound of " + std::to_string(max_bytes_) + " bytes is held by running jobs (" +
                      std::to_string(store_.bytes()) + " bytes); " + std::to_string(size) + " more do not fit");
    store_.remove(victim->first);
    entries_.erase(victim);
    ++stats_.evicted;
  }
}

void BlobCache::fetch(const std::string& digest) {
  {
    // One fetch of a digest at a time: a second asker waits for the first one's result.
    std::unique_lock lock(mutex_);
    fetched_.wait(lock, [&] { return !fetching_.count(digest); });
    if (entries_[digest].stored && store_.contains(digest)) {
      ++stats_.hits;
      return;
    }
    fetching_.insert(digest);
  }
  struct Done {
    BlobCache& c;
    const std::string& d;
    ~Done() {
      {
        std::lock_guard lock(c.mutex_);
        c.fetching_.erase(d);
      }
      c.fetched_.notify_all();
    }
  } done{*this, digest};
  std::unique_ptr<BlobStore::Upload> upload;
  try {
    source_.fetch(
        digest,
        [&](std::uint64_t size) {
          std::lock_guard lock(mutex_);
          makeRoom(size);
          upload = store_.begin(digest, size);  // reserves the size against the bound at once
        },
        [&](const char* p, std::size_t n) {
          if (!upload) {
            // The source did not state the size: the bound is checked as the bytes arrive.
            std::lock_guard lock(mutex_);
            makeRoom(0);
            upload = store_.begin(digest, std::nullopt);
          }
          upload->write(p, n);
        });
    if (!upload) {  // an empty blob, of unstated size
      std::lock_guard lock(mutex_);
      upload = store_.begin(digest, std::nullopt);
    }
    const BlobStore::Result r = upload->commit();
    std::lock_guard lock(mutex_);
    Entry& e = entries_[digest];
    e.size = r.size;
    e.stored = true;
    ++stats_.fetched;
    stats_.fetched_bytes += r.size;
  } catch (...) {
    ++stats_.failures;
    throw;
  }
}

}  // namespace lucent::server
