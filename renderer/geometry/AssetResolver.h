#pragma once
// How a scene's files find the files they reference. Every reference (a `file` field of the document, an
// OBJ's mtllib, an MTL's textures, a glTF's buffer and image URIs) is a name relative to the file that
// makes it. It is joined into a logical name relative to the scene's root ("models/car.mtl"), and the
// resolver finds that name's bytes: a file inside the scene's folder (FolderResolver), or the stored blob
// that the scene's "assets" manifest gives the name (ManifestResolver). The parser and the importers go
// through this only, so listing what a scene needs (`lucent assets`, `lucent submit`) and resolving its
// manifest on a server are the same walk and cannot disagree.
#include <cstddef>
#include <filesystem>
#include <functional>
#include <map>
#include <string>
#include <string_view>

namespace lucent {

inline constexpr std::size_t kMaxAssetNameBytes = 1024;

// The logical name that `ref` (as a file writes it) makes from the file named `from` ("" = the scene
// document, whose folder is the root): joined to from's folder, "." and empty segments dropped, ".."
// applied. Throws SceneError("", ...) when it is empty, holds a NUL or control character, is absolute
// (leading '/' or '\'), starts with a drive letter, leaves the root, or is longer than 1024 bytes.
std::string assetName(std::string_view from, std::string_view ref);
// A manifest key: the same rules, and no ".." segment at all. Returns its normal form.
std::string manifestName(std::string_view name);

class AssetResolver {
 public:
  virtual ~AssetResolver() = default;
  // Where the bytes of the logical name are. `check`: also that they exist and fit the per-file asset
  // limit (false validates the name only; the path may then be empty). Throws SceneError("", ...) with
  // Kind::TooLarge over the limit, Kind::Invalid otherwise.
  std::filesystem::path locate(const std::string& name, bool check = true) const;
  // Whether the name has bytes (exporters' "maps\tex.png": the literal name wins when it exists).
  virtual bool exists(const std::string& name) const = 0;
  // Called for every name located with check = true (the discovery of a scene's files records here).
  std::function<void(const std::string& name, const std::filesystem::path& path)> on_locate;

 protected:
  virtual std::filesystem::path find(const std::string& name, bool check) const = 0;
};

// Names are paths inside `root` (after following symbolic links); an empty root refuses every name.
class FolderResolver final : public AssetResolver {
 public:
  explicit FolderResolver(std::filesystem::path root);  // made canonical here
  const std::filesystem::path& root() const { return root_; }
  bool exists(const std::string& name) const override;
  // The logical name of a file given by its path (for the importers' path-taking entry points).
  std::string nameOf(const std::filesystem::path& file) const;

 protected:
  std::filesystem::path find(const std::string& name, bool check) const override;

 private:
  std::filesystem::path root_;
};

// Names are the manifest's keys; a key maps to the path of its stored blob (empty when the scene is
// validated without reading its files).
class ManifestResolver final : public AssetResolver {
 public:
  explicit ManifestResolver(std::map<std::string, std::filesystem::path> files) : files_(std::move(files)) {}
  bool exists(const std::string& name) const override { return files_.count(name) != 0; }

 protected:
  std::filesystem::path find(const std::string& name, bool check) const override;

 private:
  std::map<std::string, std::filesystem::path> files_;
};

}  // namespace lucent
