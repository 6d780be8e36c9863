#pragma once
// Strict scene parsing (CONTRACT §2): every error is a SceneError naming the JSON pointer of the bad value.
// nlohmann/json stays inside SceneParser.cpp. The format, with every extension, default and limit, is
// documented in docs/scene-format.md.
#include <cstddef>
#include <cstdint>
#include <filesystem>
#include <functional>
#include <optional>
#include <string>
#include <string_view>
#include <vector>

#include "renderer/core/Limits.h"
#include "renderer/scene/SceneDesc.h"

namespace lucent {

// Limits a deployment may lower (server flags); defaults are the hard limits of core/Limits.h.
struct ParseLimits {
  int max_dimension = limits::kMaxFilmDimension;
  std::int64_t max_pixels = limits::kMaxPixels;
  int max_spp = limits::kMaxSpp;
  std::size_t max_triangles = limits::kMaxTriangles;
  std::size_t max_bytes = limits::kMaxSceneBytes;
  int max_depth_json = limits::kMaxJsonDepth;
  std::size_t max_asset_files = limits::kMaxAssetFiles;          // entries of the "assets" manifest
  std::uint64_t max_asset_bytes = limits::kMaxAssetTotalBytes;   // the manifest's files in all
  std::size_t max_data_uri_bytes = limits::kMaxDataUriBytes;     // one data: URI inside a glTF file
  // The memory budget of one job in bytes (0: none). Not the parser's: carried with the other server
  // limits to where jobs are validated (estimateMemory, render/MemoryEstimate.h) and prepared
  // (RenderSession's budget).
  std::uint64_t max_job_memory = 0;
};

struct ParseOptions {
  std::filesystem::path base_dir;  // `file` paths resolve here and may not escape it
  ParseLimits limits;
  bool load_assets = true;  // false: validate file paths but do not read OBJ/glTF/textures
  // A scene with a top-level "assets" manifest ({"relative/name": "sha256:<hex>"}) resolves every file
  // reference, and every file those files reference (OBJ -> MTL -> textures, glTF -> buffers, images),
  // through the manifest only: the name's digest, then this function, which gives the path of the
  // stored blob with that digest (64 lowercase hex) or nullopt when it is not stored here. Names whose
  // blobs are absent are collected and thrown together as SceneError::Kind::MissingAssets. Unset, a
  // scene with a manifest is an error at /assets (nothing here can read blobs); a scene without one
  // resolves against base_dir as before.
  std::function<std::optional<std::filesystem::path>(std::string_view sha256)> blob_path;
  // Called with every file the scene and its files reference as it is resolved and found (with
  // load_assets): its logical name and the path its bytes were found at. sceneFiles() lists with it.
  std::function<void(const std::string& name, const std::filesystem::path& path)> on_file;
};

SceneDesc parseScene(std::string_view json, const ParseOptions& options);
// Reads the file (size-limited) and parses it with base_dir = the file's folder.
SceneDesc loadSceneFile(const std::filesystem::path& file, const ParseLimits& limits = {});
// The scene file's text, size-limited (SceneError as loadSceneFile).
std::string readSceneFile(const std::filesystem::path& file, const ParseLimits& limits = {});

// A file a scene references: its logical name (relative to the scene's folder, '/'-separated; the key of
// an "assets" manifest) and its path.
struct SceneFile {
  std::string name;
  std::filesystem::path path;
};
// Every file the scene file references, with the files those reference (OBJ -> MTL -> textures, glTF ->
// buffers and images that a used material has), found in the scene file's folder by the walk parseScene
// makes: the files a server needs to parse the scene through a manifest. Sorted by name. Throws
// SceneError as loadSceneFile does (a file that is missing, outside the folder, too large; a scene that
// already has "assets" resolves through that and lists nothing here: an error at /assets).
std::vector<SceneFile> sceneFiles(const std::filesystem::path& file, const ParseLimits& limits = {});

// Overrides from the command line (--spp, --mode, ...), validated like the document's own values.
RenderMode parseRenderMode(std::string_view name);  // throws SceneError("/render/mode", ...)
std::string_view renderModeName(RenderMode mode);

// Extension: names of the other render-setting enums, as written in the document.
std::string_view shadingName(ShadingFrequency shading);
std::string_view samplerName(SamplerType sampler);
std::string_view lightStrategyName(LightStrategy strategy);
std::string_view planModeName(PlanMode plan);

// Extension: the document's "render" object for these settings (every field written, `threads`
// omitted because it is a property of the machine, not of the scene). parseScene reads it back to
// equal settings, so a job can be re-described after command-line overrides.
std::string renderSettingsToJson(const RenderSettings& settings);

}  // namespace lucent
