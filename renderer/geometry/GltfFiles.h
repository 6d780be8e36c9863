#pragma once
// The files a glTF document references, found and checked before tinygltf parses it (internal to the
// glTF importer). tinygltf reads external buffers and images itself, through FsCallbacks, and it indexes
// a buffer view's bytes (`&buffer.data[byteOffset]`) before any check of ours can run: so every URI is
// resolved through the scene's AssetResolver here, every buffer view is checked against its buffer's
// declared length here, and the callbacks hand tinygltf only the files found here.
#include <tiny_gltf.h>

#include <cstddef>
#include <filesystem>
#include <map>
#include <set>
#include <string>
#include <string_view>
#include <vector>

namespace lucent {

class AssetResolver;

struct GltfFiles {
  bool binary = false;                               // GLB (by its magic), else glTF text
  std::map<std::string, std::filesystem::path> buffers;  // a buffer's URI as tinygltf decodes it -> the file
  std::set<std::string> imageUris;                   // image URIs as tinygltf decodes them (not read by it)
  std::vector<std::string> imageNames;               // per image: its file's logical name, "" if embedded
  // tinygltf's filesystem, confined to the files above. Images come back as one placeholder byte: they
  // are read later, when a material that is used has them, by the texture system.
  tinygltf::FsCallbacks callbacks() const;
};

// Throws Error (malformed document) or SceneError("", ...) (a reference that does not resolve; Kind::TooLarge
// for a data: URI over `max_data_uri_bytes` or buffers over limits::kMaxGltfBufferBytes in all).
GltfFiles scanGltfFiles(std::string_view bytes, const AssetResolver& files, const std::string& name,
                        std::size_t max_data_uri_bytes);

}  // namespace lucent
