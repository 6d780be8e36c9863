#pragma once
// Files of a job under --data: final images and the resumable film checkpoint. Every write goes to a
// temp file in the same folder, is fsync'ed and renamed (and the folder fsync'ed), so a crash leaves the
// old file or the new one, never a torn one. Stale *.tmp files are removed at start. A write the disk
// refuses throws IoError (renderer/core/Error.h); the worker pool applies the storage policy to it.
#include <cstddef>
#include <cstdint>
#include <filesystem>
#include <memory>
#include <optional>
#include <initializer_list>
#include <string>
#include <string_view>

#include "renderer/image/Film.h"

namespace lucent::server {

struct Checkpoint {
  std::uint64_t spp = 0;      // samples already in the film
  double seconds = 0;         // render seconds already spent
  std::string convergence;    // JSON array so far
  Film film;
};

// A stored file open for reading in pieces (a download streams it; it never is in memory whole). The
// descriptor is opened once, so a replace (writeFileAtomic renames over the path) or a removal of the
// path while it is open changes nothing it reads; size() is the size at open.
class StoredFile {
public:
  // nullptr when the file is absent, not a regular file or empty.
  static std::unique_ptr<StoredFile> open(const std::filesystem::path& path);
  ~StoredFile();
  StoredFile(const StoredFile&) = delete;
  StoredFile& operator=(const StoredFile&) = delete;

  std::uint64_t size() const { return size_; }
  // Reads up to `len` bytes at `offset` into `out` (thread-safe: pread). Returns the count: less than
  // asked only past size() or when the file was truncated in place underneath, 0 on a read error.
  std::size_t read(std::uint64_t offset, char* out, std::size_t len) const;

private:
  StoredFile(int fd, std::uint64_t size) : fd_(fd), size_(size) {}
  int fd_;
  std::uint64_t size_;
};

class ResultStore {
public:
  explicit ResultStore(std::filesystem::path root);  // creates <root>/jobs, removes stale temp files

  const std::filesystem::path& root() const { return root_; }
  // image.{png,exr}: the job's image; raw.{png,exr} (`raw`): a denoising job's raw image.
  std::filesystem::path imagePath(const std::string& id, bool exr, bool raw = false) const;
  // PNG and EXR of the film, resolved strip by strip (no whole-frame image beside it: 12 bytes a pixel).
  // A film with feature layers (a denoising job) writes them into its raw EXR (renderer/denoise/
  // FeatureLayers.h). With `denoised`, that is the job's image (colour only) and the film's means go to
  // raw.{png,exr}.
  // All or none: a failure removes what was written and throws (IoError when the disk refused: every
  // write, fsync and rename is checked, so a short file is never taken for an image).
  void writeImages(const std::string& id, const Film& film, const Image* denoised = nullptr) const;
  void removeImages(const std::string& id) const;
  // The stored final image, open for streaming; nullptr when there is none (or it is empty).
  std::unique_ptr<StoredFile> openImage(const std::string& id, bool exr, bool raw = false) const;
  bool hasImage(const std::string& id, bool exr, bool raw = false) const;  // without opening or reading it

  void saveCheckpoint(const std::string& id, const Checkpoint& cp) const;
  // The same without copying the film: it is streamed to the file through `scratch` (1 MB, reused across
  // checkpoints of a job; a whole serialized 4K film would be ~370 MB).
  void saveCheckpoint(const std::string& id, std::uint64_t spp, double seconds, const std::string& convergence,
                      const Film& film, std::string& scratch) const;
  // nullopt when absent or unreadable (a damaged checkpoint only costs a restart from zero).
  std::optional<Checkpoint> loadCheckpoint(const std::string& id) const;
  void removeCheckpoint(const std::string& id) const;
  bool hasCheckpoint(const std::string& id) const;

  // Atomic replace of `path` by `bytes` (temp + fsync + rename + fsync of the folder).
  static void writeFileAtomic(const std::filesystem::path& path, const std::string& bytes);
  // ... of the concatenation of `parts`.
  static void writeFileAtomic(const std::filesystem::path& path, std::initializer_list<std::string_view> parts);

private:
  std::filesystem::path jobDir(const std::string& id) const;
  std::filesystem::path root_;
};

}  // namespace lucent::server
