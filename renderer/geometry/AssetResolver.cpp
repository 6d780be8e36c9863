#include "renderer/geometry/AssetResolver.h"

#include <system_error>
#include <vector>

#include "renderer/core/Error.h"
#include "renderer/core/Limits.h"

namespace lucent {
namespace fs = std::filesystem;

namespace {

[[noreturn]] void bad(const std::string& why, SceneError::Kind kind = SceneError::Kind::Invalid) {
  throw SceneError("", why, kind);
}

bool isInside(const fs::path& root, const fs::path& p) {
  auto r = root.begin(), q = p.begin();
  for (; r != root.end(); ++r, ++q) {
    if (r->empty()) continue;  // trailing separator
    if (q == p.end() || *r != *q) return false;
  }
  return true;
}

void split(std::string_view s, std::vector<std::string_view>& out) {
  std::size_t start = 0;
  while (start <= s.size()) {
    const std::size_t end = std::min(s.find('/', start), s.size());
    out.push_back(s.substr(start, end - start));
    start = end + 1;
  }
}

}  // namespace

std::string assetName(std::string_view from, std::string_view ref) {
  const std::string shown(ref);
  if (ref.empty()) bad("file path is empty");
  for (unsigned char c : ref) {
    if (c == 0) bad("file path contains a NUL byte");
    if (c < 0x20 || c == 0x7f) bad("file path contains a control character");
  }
  if (ref[0] == '/' || ref[0] == '\\')
    bad("absolute paths are not allowed ('" + shown + "'); give a path relative to the scene's folder");
  // "C:x" is relative to drive C's current folder on Windows: never a name inside the scene.
  const auto letter = static_cast<unsigned char>(ref[0]);
  if (ref.size() >= 2 && ref[1] == ':' && ((letter | 0x20) >= 'a' && (letter | 0x20) <= 'z'))
    bad("drive letters are not allowed ('" + shown + "'); give a path relative to the scene's folder");
  std::vector<std::string_view> segments, parts;
  if (const auto slash = from.rfind('/'); slash != std::string_view::npos) split(from.substr(0, slash), segments);
  split(ref, segments);
  for (std::string_view s : segments) {
    if (s.empty() || s == ".") continue;
    if (s == "..") {
      if (parts.empty()) bad("'" + shown + "' is outside the scene's folder");
      parts.pop_back();
    } else {
      parts.push_back(s);
    }
  }
  if (parts.empty()) bad("'" + shown + "' does not name a file");
  std::string name;
  for (std::string_view p : parts) {
    if (!name.empty()) name += '/';
    name += p;
  }
  if (name.size() > kMaxAssetNameBytes)
    bad("file path has " + std::to_string(name.size()) + " bytes; the limit is " + std::to_string(kMaxAssetNameBytes));
  return name;
}

std::string manifestName(std::string_view name) {
  std::vector<std::string_view> segments;
  split(name, segments);
  for (std::string_view s : segments)
    if (s == "..") bad("asset names may not contain '..' segments");
  return assetName("", name);
}

fs::path AssetResolver::locate(const std::string& name, bool check) const {
  fs::path p = find(name, check);
  if (check && on_locate) on_locate(name, p);
  return p;
}

FolderResolver::FolderResolver(fs::path root) {
  if (root.empty()) return;
  std::error_code ec;
  root_ = fs::weakly_canonical(fs::absolute(root, ec), ec);
  if (ec) root_.clear();
}

bool FolderResolver::exists(const std::string& name) const {
  if (root_.empty()) return false;
  std::error_code ec;
  return fs::exists(root_ / name, ec);
}

std::string FolderResolver::nameOf(const fs::path& file) const {
  std::error_code ec;
  const fs::path rel = fs::absolute(file, ec).lexically_normal().lexically_relative(root_);
  const std::string s = rel.generic_string();
  if (ec || rel.empty() || s == ".." || s.rfind("../", 0) == 0)
    bad(std::string("'").append(file.string()).append("' is outside the scene's folder"));  // (GCC 12's -Wrestrict on "'" + s)
  return s;
}

fs::path FolderResolver::find(const std::string& name, bool check) const {
  if (root_.empty()) bad("file references need an asset folder, and none is configured");
  std::error_code ec;
  const fs::path lexical = root_ / name;
  const fs::path full = fs::weakly_canonical(lexical, ec);
  if (ec) bad("cannot resolve '" + name + "': " + ec.message());
  // weakly_canonical follows symlinks, so a link inside the folder pointing out of it lands here too.
  if (!isInside(root_, full)) bad("'" + name + "' is outside the scene's folder");
  if (fs::is_symlink(fs::symlink_status(lexical, ec)) && !fs::exists(fs::status(lexical, ec)))
    bad("'" + name + "' is a dangling symbolic link");
  if (check) {
    if (!fs::is_regular_file(full, ec)) bad("file '" + name + "' not found");
    const auto size = fs::file_size(full, ec);
    if (ec) bad("cannot read '" + name + "': " + ec.message());
    if (size > limits::kMaxAssetBytes)
      bad("file '" + name + "' has " + std::to_string(size) + " bytes; the limit is " +
              std::to_string(limits::kMaxAssetBytes),
          SceneError::Kind::TooLarge);
  }
  return full;
}

fs::path ManifestResolver::find(const std::string& name, bool check) const {
  const auto it = files_.find(name);
  if (it == files_.end()) bad("'" + name + "' is not in the scene's assets");
  if (check && it->second.empty()) bad("'" + name + "': its blob is not readable here");
  return it->second;
}

}  // namespace lucent
