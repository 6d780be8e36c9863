#pragma once
// Every input limit in one place. The server may lower them per deployment (never raise past these).
#include <cstddef>
#include <cstdint>

namespace lucent::limits {

inline constexpr int kMaxFilmDimension = 8192;           // width or height, pixels
inline constexpr std::int64_t kMaxPixels = 16'777'216;   // width * height (4096^2)
inline constexpr int kMaxSpp = 1'048'576;                // samples per pixel
inline constexpr int kMaxDepth = 1024;                   // path bounces
inline constexpr std::size_t kMaxTriangles = 20'000'000; // after subdivision/import
inline constexpr std::size_t kMaxSceneBytes = 64u << 20; // JSON document
inline constexpr std::size_t kMaxAssetBytes = 256u << 20; // one OBJ/glTF/texture file
inline constexpr std::size_t kMaxAssetFiles = 10'000;    // entries of a scene's "assets" manifest
inline constexpr std::uint64_t kMaxAssetTotalBytes = std::uint64_t(4) << 30;  // all of a manifest's files
inline constexpr std::size_t kMaxDataUriBytes = 64u << 20;  // one data: URI inside a glTF file (encoded)
inline constexpr std::uint64_t kMaxGltfBufferBytes = std::uint64_t(1) << 30;  // all buffers of one glTF file
inline constexpr int kMaxJsonDepth = 64;                 // nesting of the scene document
inline constexpr int kMaxSubdivide = 6;                  // Loop levels (4^6 = 4096x triangles)
inline constexpr int kMaxTextures = 256;
inline constexpr int kMaxTextureDimension = 16384;
inline constexpr int kMaxShapes = 100'000;
inline constexpr int kMaxLights = 10'000;
inline constexpr double kMaxSeconds = 7 * 24 * 3600.0;   // time budget of one job
inline constexpr double kMaxCoordinate = 1e15;           // |any position component|

}  // namespace lucent::limits
