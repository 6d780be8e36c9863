#include "server/assets/BlobStore.h"

#include <fcntl.h>
#include <openssl/evp.h>
#include <sys/stat.h>
#include <unistd.h>

#include <cerrno>
#include <cstring>
#include <random>
#include <set>

namespace lucent::server {
namespace fs = std::filesystem;

namespace {

constexpr std::size_t kPiece = 1u << 20;           // write() buffers this much before a write(2)
constexpr std::uint64_t kWriteback = 8ull << 20;   // writeback is started every this many bytes

std::string hex(const unsigned char* p, std::size_t n) {
  static constexpr char digits[] = "0123456789abcdef";
  std::string s(2 * n, '0');
  for (std::size_t i = 0; i < n; ++i) {
    s[2 * i] = digits[p[i] >> 4];
    s[2 * i + 1] = digits[p[i] & 15];
  }
  return s;
}

std::string tempName() {
  static std::atomic<std::uint64_t> counter{0};
  thread_local std::mt19937_64 rng{std::random_device{}()};
  char buf[64];
  std::snprintf(buf, sizeof buf, "%016llx-%llu.part", static_cast<unsigned long long>(rng()),
                static_cast<unsigned long long>(counter.fetch_add(1)));
  return buf;
}

// fsync of a folder, so that a rename into it (or its own creation) survives a crash. Returns errno or 0.
int syncFolder(const fs::path& dir) {
  const int fd = ::open(dir.c_str(), O_RDONLY | O_DIRECTORY | O_CLOEXEC);
  if (fd < 0) return errno;
  const int rc = ::fsync(fd) == 0 ? 0 : errno;
  ::close(fd);
  return rc;
}

StorageFull::Reason reasonOf(int error) {
  return error == ENOSPC || error == EDQUOT || error == EFBIG ? StorageFull::Reason::NoSpace : StorageFull::Reason::Io;
}

}  // namespace

bool isBlobDigest(std::string_view s) {
  if (s.size() != 64) return false;
  for (char c : s)
    if (!((c >= '0' && c <= '9') || (c >= 'a' && c <= 'f'))) return false;
  return true;
}

std::string_view storageFullReasonName(StorageFull::Reason r) {
  switch (r) {
    case StorageFull::Reason::Quota: return "quota";
    case StorageFull::Reason::NoSpace: return "no_space";
    case StorageFull::Reason::Io: return "io";
  }
  return "io";
}

// ---- the SHA-256 of an upload (OpenSSL EVP) --------------------------------------------------------

struct BlobStore::Upload::Hash {
  EVP_MD_CTX* ctx = EVP_MD_CTX_new();
  Hash() {
    if (!ctx || EVP_DigestInit_ex(ctx, EVP_sha256(), nullptr) != 1) throw std::runtime_error("SHA-256 unavailable");
  }
  ~Hash() { EVP_MD_CTX_free(ctx); }
  void update(const char* p, std::size_t n) {
    if (EVP_DigestUpdate(ctx, p, n) != 1) throw std::runtime_error("SHA-256 update failed");
  }
  std::string finish() {
    unsigned char md[EVP_MAX_MD_SIZE];
    unsigned int len = 0;
    if (EVP_DigestFinal_ex(ctx, md, &len) != 1) throw std::runtime_error("SHA-256 final failed");
    return hex(md, len);
  }
};

// ---- the store -------------------------------------------------------------------------------------

BlobStore::BlobStore(BlobStoreOptions options) : options_(std::move(options)) {
  fs::create_directories(options_.root / "sha256");
  fs::create_directories(options_.root / "tmp");
  // Uploads that an earlier process did not finish (it was killed, the machine went down): never
  // visible, and now gone.
  std::error_code ec;
  for (auto it = fs::directory_iterator(options_.root / "tmp", ec); !ec && it != fs::directory_iterator();
       it.increment(ec))
    fs::remove_all(it->path(), ec);
  for (const BlobInfo& b : list()) {
    bytes_ += b.size;
    ++count_;
  }
}

BlobStore::~BlobStore() = default;

fs::path BlobStore::blobPath(std::string_view digest) const {
  return options_.root / "sha256" / std::string(digest.substr(0, 2)) / std::string(digest);
}

std::optional<fs::path> BlobStore::path(std::string_view digest) const {
  if (!isBlobDigest(digest)) return std::nullopt;
  fs::path p = blobPath(digest);
  struct stat st {};
  if (::stat(p.c_str(), &st) != 0 || !S_ISREG(st.st_mode)) return std::nullopt;
  return p;
}

std::optional<std::uint64_t> BlobStore::size(std::string_view digest) const {
  if (!isBlobDigest(digest)) return std::nullopt;
  struct stat st {};
  if (::stat(blobPath(digest).c_str(), &st) != 0 || !S_ISREG(st.st_mode)) return std::nullopt;
  return static_cast<std::uint64_t>(st.st_size);
}

bool BlobStore::touch(std::string_view digest) const {
  if (!isBlobDigest(digest)) return false;
  return ::utimensat(AT_FDCWD, blobPath(digest).c_str(), nullptr, 0) == 0;
}

std::vector<std::string> BlobStore::missing(const std::vector<std::string>& digests) const {
  std::vector<std::string> out;
  std::set<std::string_view> seen;
  for (const std::string& d : digests) {
    if (!seen.insert(d).second) continue;
    if (!touch(d)) out.push_back(d);
  }
  return out;
}

std::vector<BlobInfo> BlobStore::list() const {
  std::vector<BlobInfo> out;
  std::error_code ec;
  for (auto it = fs::recursive_directory_iterator(options_.root / "sha256", ec);
       !ec && it != fs::recursive_directory_iterator(); it.increment(ec)) {
    const std::string name = it->path().filename().string();
    if (it.depth() != 1 || !isBlobDigest(name)) continue;
    std::error_code e;
    if (!it->is_regular_file(e)) continue;
    BlobInfo b;
    b.digest = name;
    b.size = it->file_size(e);
    b.mtime = it->last_write_time(e);
    if (!e) out.push_back(std::move(b));
  }
  return out;
}

BlobStore::Collected BlobStore::collect(const std::function<bool(std::string_view)>& keep, fs::file_time_type cutoff) {
  Collected c;
  for (const BlobInfo& b : list()) {
    if (keep(b.digest)) continue;
    const fs::path p = blobPath(b.digest);
    std::lock_guard lock(mutex_);
    // Read again under the lock: a touch or a re-upload since the scan makes it young again.
    std::error_code ec;
    const auto mtime = fs::last_write_time(p, ec);
    if (ec || mtime >= cutoff) continue;
    const auto size = fs::file_size(p, ec);
    if (ec || !fs::remove(p, ec) || ec) continue;
    bytes_ -= std::min(bytes_, size);
    count_ -= std::min<std::size_t>(count_, 1);
    ++c.blobs;
    c.bytes += size;
  }
  stats_.collected += c.blobs;
  return c;
}

bool BlobStore::remove(std::string_view digest) {
  if (!erase(digest)) return false;
  ++stats_.collected;
  return true;
}

bool BlobStore::erase(std::string_view digest) {
  if (!isBlobDigest(digest)) return false;
  const fs::path p = blobPath(digest);
  std::lock_guard lock(mutex_);
  std::error_code ec;
  const auto size = fs::file_size(p, ec);
  if (ec || !fs::remove(p, ec) || ec) return false;
  bytes_ -= std::min(bytes_, size);
  count_ -= std::min<std::size_t>(count_, 1);
  return true;
}

std::uint64_t BlobStore::bytes() const {
  std::lock_guard lock(mutex_);
  return bytes_;
}

std::uint64_t BlobStore::reserved() const {
  std::lock_guard lock(mutex_);
  return reserved_;
}

std::size_t BlobStore::count() const {
  std::lock_guard lock(mutex_);
  return count_;
}

bool BlobStore::tryReserve(std::uint64_t n) {
  std::lock_guard lock(mutex_);
  const std::uint64_t max = options_.max_store_bytes;
  if (max > 0 && (bytes_ + reserved_ > max || n > max - bytes_ - reserved_)) return false;
  reserved_ += n;
  return true;
}

void BlobStore::reserve(std::uint64_t n) {
  if (tryReserve(n)) return;
  std::lock_guard lock(mutex_);
  const std::uint64_t max = options_.max_store_bytes;
  {
    ++stats_.quota_refusals;
    throw StorageFull(StorageFull::Reason::Quota, 0,
                      "the blob store holds " + std::to_string(bytes_) + " bytes (" + std::to_string(reserved_) +
                          " more in uploads); " + std::to_string(n) + " more would exceed its quota of " +
                          std::to_string(max) + " bytes");
  }
}

void BlobStore::unreserve(std::uint64_t n) {
  std::lock_guard lock(mutex_);
  reserved_ -= std::min(reserved_, n);
}

void BlobStore::failWrite(int error, const std::string& what) {
  StorageFull e(reasonOf(error), error, "blob store: " + what + ": " + std::strerror(error));
  ++stats_.write_failures;
  if (options_.on_write_failure) options_.on_write_failure(e);
  throw e;
}

std::unique_ptr<BlobStore::Upload> BlobStore::begin(const std::optional<std::string>& digest,
                                                     std::optional<std::uint64_t> size) {
  if (digest && !isBlobDigest(*digest)) throw std::invalid_argument("a digest is 64 lowercase hex digits");
  const std::uint64_t max = options_.max_blob_bytes;
  if (size && *size > max)
    throw BlobTooLarge(max, "the blob has " + std::to_string(*size) + " bytes; the limit is " + std::to_string(max));
  if (digest) {
    if (const auto have = this->size(*digest)) {
      if (size && *size != *have)
        throw DigestMismatch("", "the blob with this digest has " + std::to_string(*have) + " bytes, the body " +
                                     std::to_string(*size));
      return std::unique_ptr<Upload>(new Upload(*this, digest, size, /*existing=*/true));
    }
  }
  return std::unique_ptr<Upload>(new Upload(*this, digest, size, /*existing=*/false));
}

// ---- one upload ------------------------------------------------------------------------------------

BlobStore::Upload::Upload(BlobStore& store, std::optional<std::string> digest, std::optional<std::uint64_t> size,
                          bool existing)
    : store_(store), digest_(std::move(digest)), declared_(size), existing_(existing) {
  if (existing_) return;
  if (declared_) {
    store_.reserve(*declared_);
    reservedHere_ = *declared_;
  }
  hash_ = std::make_unique<Hash>();
  tmp_ = store_.options_.root / "tmp" / tempName();
  fd_ = ::open(tmp_.c_str(), O_WRONLY | O_CREAT | O_EXCL | O_CLOEXEC, 0644);
  if (fd_ < 0) {
    const int e = errno;
    store_.unreserve(reservedHere_);
    reservedHere_ = 0;
    done_ = true;
    store_.failWrite(e, "cannot create " + tmp_.string());
  }
  buffer_.reserve(kPiece);
}

BlobStore::Upload::~Upload() {
  if (!done_) discard();
}

void BlobStore::Upload::discard() {
  done_ = true;
  if (fd_ >= 0) ::close(fd_);
  fd_ = -1;
  if (!tmp_.empty()) ::unlink(tmp_.c_str());
  store_.unreserve(reservedHere_);
  reservedHere_ = 0;
}

void BlobStore::Upload::write(const char* data, std::size_t len) {
  if (done_) throw std::logic_error("write after the upload ended");
  received_ += len;
  store_.stats_.bytes_received += len;
  const std::uint64_t max = store_.options_.max_blob_bytes;
  if (declared_ && received_ > *declared_) {
    discard();
    throw BlobTooLarge(*declared_, "more bytes than the declared " + std::to_string(*declared_));
  }
  if (received_ > max) {
    discard();
    throw BlobTooLarge(max, "the blob exceeds the limit of " + std::to_string(max) + " bytes");
  }
  if (existing_) return;  // read and dropped: the store has these bytes
  if (received_ > reservedHere_) {
    // A body of unknown length reserves the quota as it grows: a piece ahead, or what it needs when a
    // piece does not fit any more.
    const std::uint64_t need = received_ - reservedHere_;
    std::uint64_t more = std::min<std::uint64_t>(std::max<std::uint64_t>(need, kPiece), max - reservedHere_);
    if (!store_.tryReserve(more)) {
      more = need;
      try {
        store_.reserve(more);
      } catch (...) {
        discard();
        throw;
      }
    }
    reservedHere_ += more;
  }
  hash_->update(data, len);
  while (len > 0) {
    const std::size_t n = std::min(len, kPiece - buffer_.size());
    buffer_.insert(buffer_.end(), data, data + n);
    data += n;
    len -= n;
    if (buffer_.size() == kPiece) flush();
  }
}

void BlobStore::Upload::flush() {
  std::size_t off = 0;
  while (off < buffer_.size()) {
    const ssize_t n = ::write(fd_, buffer_.data() + off, buffer_.size() - off);
    if (n < 0 && errno == EINTR) continue;
    if (n <= 0) {
      const int e = n < 0 ? errno : EIO;
      discard();
      store_.failWrite(e, "cannot write an upload");
    }
    off += static_cast<std::size_t>(n);
  }
  written_ += buffer_.size();
  buffer_.clear();
  // Start the writeback of what is written now, so that the fsync at the end has little left to do and
  // dirty pages never pile up to the whole blob.
  if (written_ - synced_ >= kWriteback) {
    (void)::sync_file_range(fd_, static_cast<off_t>(synced_), static_cast<off_t>(written_ - synced_),
                            SYNC_FILE_RANGE_WRITE);
    synced_ = written_;
  }
}

BlobStore::Result BlobStore::Upload::commit() {
  if (done_) throw std::logic_error("commit after the upload ended");
  Result r;
  r.size = received_;
  if (existing_) {
    done_ = true;
    if (declared_ && received_ != *declared_) throw DigestMismatch("", "the body ended before its declared length");
    r.digest = *digest_;
    r.outcome = Outcome::AlreadyStored;
    store_.touch(r.digest);
    ++store_.stats_.already_stored;
    return r;
  }
  if (declared_ && received_ != *declared_) {
    discard();
    ++store_.stats_.mismatches;
    throw DigestMismatch("", "the body has " + std::to_string(received_) + " bytes, not the declared " +
                                 std::to_string(*declared_));
  }
  flush();
  r.digest = hash_->finish();
  if (digest_ && r.digest != *digest_) {
    discard();
    ++store_.stats_.mismatches;
    throw DigestMismatch(r.digest, "the body's SHA-256 is " + r.digest + ", not the digest in the path");
  }
  if (::fsync(fd_) != 0) {
    const int e = errno;
    discard();
    store_.failWrite(e, "cannot fsync an upload");
  }
  const int closed = ::close(fd_);
  fd_ = -1;
  if (closed != 0) {
    const int e = errno;
    discard();
    store_.failWrite(e, "cannot close an upload");
  }
  const fs::path final = store_.blobPath(r.digest);
  const fs::path dir = final.parent_path();
  std::error_code ec;
  const bool newDir = !fs::exists(dir, ec);
  if (newDir && !fs::create_directories(dir, ec) && ec) {
    discard();
    store_.failWrite(ec.value(), "cannot create " + dir.string());
  }
  int renameError = 0;
  {
    std::lock_guard lock(store_.mutex_);
    struct stat st {};
    if (::stat(final.c_str(), &st) == 0) {
      // A twin upload of the same bytes finished first: the blob is there, this copy is not needed.
      r.outcome = Outcome::AlreadyStored;
    } else if (::rename(tmp_.c_str(), final.c_str()) != 0) {
      renameError = errno;
    } else {
      tmp_.clear();
      store_.bytes_ += r.size;
      ++store_.count_;
    }
  }
  discard();  // removes the temp file (of a twin, or after a failed rename), gives the reservation back
  if (renameError != 0) store_.failWrite(renameError, "cannot rename an upload into place");
  if (r.outcome == Outcome::AlreadyStored) {
    store_.touch(r.digest);
    ++store_.stats_.already_stored;
    return r;
  }
  // The rename is durable once its folder is (and a new fan-out folder once the folder above it is).
  int e = syncFolder(dir);
  if (e == 0 && newDir) e = syncFolder(dir.parent_path());
  if (e != 0) {
    // The blob is complete and visible; only its durability across a crash is in doubt. Take it back
    // rather than answer 201 for a blob that might vanish.
    store_.erase(r.digest);
    store_.failWrite(e, "cannot fsync the folder of " + r.digest);
  }
  ++store_.stats_.stored;
  if (store_.options_.on_write_success) store_.options_.on_write_success();
  return r;
}

}  // namespace lucent::server
