// The scene parser's file references: names relative to the scene's folder, found through the scene's
// AssetResolver (its folder, or its manifest of stored blobs; ParseAssets.cpp), sizes bounded.
#include "renderer/scene/Parser.h"

namespace lucent::parse {

// A `file` value of the document: a name relative to the scene's root.
Parser::FileRef Parser::resolveFile(const json& j, const std::string& ptr, bool mustExist) {
  const std::string& s = readString(j, ptr);
  try {
    FileRef f;
    f.name = assetName("", s);
    f.path = files_->locate(f.name, mustExist);
    return f;
  } catch (const SceneError& e) {
    fail(ptr, e.what(), e.kind());
  }
}

// A file one of the scene's files references (already a logical name), its errors at `ptr`.
fs::path Parser::locate(const std::string& name, const std::string& ptr, const std::string& context) {
  try {
    return files_->locate(name);
  } catch (const SceneError& e) {
    fail(ptr, context + e.what(), e.kind());
  }
}

void Parser::countTexture(const std::string& name, const std::string& ptr) {
  textureFiles_.insert(name);
  if (textureFiles_.size() > static_cast<std::size_t>(limits::kMaxTextures))
    fail(ptr, "more than " + std::to_string(limits::kMaxTextures) + " texture files", Kind::TooLarge);
}

}  // namespace lucent::parse
