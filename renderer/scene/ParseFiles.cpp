// The scene parser's file references: relative paths confined to the scene's folder, sizes bounded.
#include "renderer/scene/Parser.h"

namespace lucent::parse {

// A `file` value: a relative path that stays inside the base folder (after resolving symlinks).
fs::path Parser::resolveFile(const json& j, const std::string& ptr, bool mustExist) {
  const std::string& s = readString(j, ptr);
  if (s.empty()) fail(ptr, "file path is empty");
  for (unsigned char ch : s)
    if (ch < 0x20) fail(ptr, "file path contains a control character");
  const fs::path rel(s);
  if (rel.is_absolute() || rel.has_root_directory() || rel.has_root_name())
    fail(ptr, "absolute paths are not allowed ('" + s + "'); give a path relative to the scene's folder");
  if (root_.empty()) fail(ptr, "file references need an asset folder, and none is configured");
  std::error_code ec;
  const fs::path lexical = root_ / rel;
  const fs::path full = fs::weakly_canonical(lexical, ec);
  if (ec) fail(ptr, "cannot resolve '" + s + "': " + ec.message());
  // weakly_canonical follows symlinks, so a link inside the folder pointing out of it lands here too.
  if (!isInside(root_, full)) fail(ptr, "'" + s + "' is outside the scene's folder");
  if (fs::is_symlink(fs::symlink_status(lexical, ec)) && !fs::exists(fs::status(lexical, ec)))
    fail(ptr, "'" + s + "' is a dangling symbolic link");
  if (mustExist) checkAsset(full, ptr, s);
  return full;
}

void Parser::checkAsset(const fs::path& full, const std::string& ptr, const std::string& shown) {
  std::error_code ec;
  if (!fs::is_regular_file(full, ec)) fail(ptr, "file '" + shown + "' not found");
  const auto size = fs::file_size(full, ec);
  if (ec) fail(ptr, "cannot read '" + shown + "': " + ec.message());
  if (size > limits::kMaxAssetBytes)
    fail(ptr,
         "file '" + shown + "' has " + std::to_string(size) + " bytes; the limit is " +
             std::to_string(limits::kMaxAssetBytes),
         Kind::TooLarge);
}

void Parser::countTexture(const fs::path& file, const std::string& ptr) {
  textureFiles_.insert(file.string());
  if (textureFiles_.size() > static_cast<std::size_t>(limits::kMaxTextures))
    fail(ptr, "more than " + std::to_string(limits::kMaxTextures) + " texture files", Kind::TooLarge);
}

}  // namespace lucent::parse
