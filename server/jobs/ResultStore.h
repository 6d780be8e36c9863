#pragma once
// Files of a job under --data: final images and the resumable film checkpoint. Every write goes to a
// temp file in the same folder, is fsync'ed and renamed (and the folder fsync'ed), so a crash leaves the
// old file or the new one, never a torn one. Stale *.tmp files are removed at start.
#include <cstdint>
#include <filesystem>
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

class ResultStore {
public:
  explicit ResultStore(std::filesystem::path root);  // creates <root>/jobs, removes stale temp files

  const std::filesystem::path& root() const { return root_; }
  std::filesystem::path imagePath(const std::string& id, bool exr) const;
  // PNG and EXR of the film, resolved strip by strip (no whole-frame image beside it: 12 bytes a pixel).
  void writeImages(const std::string& id, const Film& film) const;
  std::optional<std::string> readImage(const std::string& id, bool exr) const;

  void saveCheckpoint(const std::string& id, const Checkpoint& cp) const;
  // The same without copying the film: it is streamed to the file through `scratch` (1 MB, reused across
  // checkpoints of a job; a whole serialized 4K film would be ~370 MB).
  void saveCheckpoint(const std::string& id, std::uint64_t spp, double seconds, const std::string& convergence,
                      const Film& film, std::string& scratch) const;
  // nullopt when absent or unreadable (a damaged checkpoint only costs a restart from zero).
  std::optional<Checkpoint> loadCheckpoint(const std::string& id) const;
  void removeCheckpoint(const std::string& id) const;

  // Atomic replace of `path` by `bytes` (temp + fsync + rename + fsync of the folder).
  static void writeFileAtomic(const std::filesystem::path& path, const std::string& bytes);
  // ... of the concatenation of `parts`.
  static void writeFileAtomic(const std::filesystem::path& path, std::initializer_list<std::string_view> parts);

private:
  std::filesystem::path jobDir(const std::string& id) const;
  std::filesystem::path root_;
};

}  // namespace lucent::server
