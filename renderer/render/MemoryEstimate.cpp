#include "renderer/render/MemoryEstimate.h"

#include <algorithm>
#include <map>
#include <utility>

#include "renderer/core/Error.h"
#include "renderer/core/MemoryBudget.h"
#include "renderer/core/Parallel.h"
#include "renderer/denoise/Denoiser.h"
#include "renderer/geometry/Camera.h"
#include "renderer/image/Film.h"
#include "renderer/image/ImageIO.h"
#include "renderer/raster/Rasterizer.h"
#include "renderer/render/Render.h"
#include "renderer/shading/Materials.h"

namespace lucent {

namespace {

// Embree's BVH (high quality) at its build-time peak, with its vertex and index copies, per triangle
// and per user primitive (a sphere): 129-131 bytes a triangle measured (TraceScene::memoryBytes(), a
// subdivided cube of 3 072 and 49 152 triangles), plus TraceScene's own 32-byte triangle record;
// rounded up.
constexpr std::uint64_t kBvhBytesPerTriangle = 192;
constexpr std::uint64_t kBvhBytesPerSphere = 256;
// The rasterizer's per-vertex arrays (positions, normals, uvs, tangents, colours, clip positions,
// Gouraud terms, shape) and per-triangle arrays (indices, shape, material, setup and bins).
constexpr std::uint64_t kRasterBytesPerVertex = 128;
constexpr std::uint64_t kRasterBytesPerTriangle = 128;
// The partial images a server job publishes (two, box-filtered down to 1280x720 at most).
constexpr std::uint64_t kPreviewPixels = 1280 * 720;

std::uint64_t meshBytes(const TriangleMesh& m) {
  return m.positions.capacity() * sizeof(Vec3) + m.normals.capacity() * sizeof(Vec3) + m.uvs.capacity() * sizeof(Vec2) +
         m.tangents.capacity() * sizeof(Vec4) + m.colors.capacity() * sizeof(Color) +
         m.indices.capacity() * sizeof(std::uint32_t);
}

// Texels of one image as TextureCache stores them (shading/Texture.h): bytes for an 8-bit file, halves
// otherwise; one channel for coverage and for files of one or two channels, three for colour (an RGB
// file of equal channels will take one, which its header cannot tell: the estimate is an upper bound).
std::uint64_t textureBytes(const ColorDesc& d, bool normalMap) {
  ImageInfo info;
  try {
    info = d.bytes ? decodeImageInfo(*d.bytes) : readImageInfo(d.file, d.name);
  } catch (const Error&) {
    return 0;
  }
  const bool coverage = d.channels != ImageChannels::Rgb;
  const int channels = coverage || info.channels < 3 ? 1 : 3;
  // An 8-bit RGB file read as alpha-or-grey without an alpha channel keeps the grey mean as halves.
  const bool halves = info.bytes_per_channel != 1 || (d.channels == ImageChannels::AlphaOrGrey && info.channels == 3);
  const auto format = halves ? MipMap::Format::Half : MipMap::Format::Byte;
  std::uint64_t bytes = MipMap::storageBytes(info.width, info.height, channels, format);
  // A grey normal map is a height map: its normal map (three halves a texel) is made at load.
  if (normalMap && channels == 1) bytes += MipMap::storageBytes(info.width, info.height, 3, MipMap::Format::Half);
  return bytes;
}

}  // namespace

std::string MemoryEstimate::describe() const {
  std::string s = formatBytes(total()) + " (film " + formatBytes(film) + ", geometry " + formatBytes(geometry) +
                  ", BVH or raster buffers " + formatBytes(accel) + ", textures " + formatBytes(textures);
  if (features > 0) s += ", feature buffers " + formatBytes(features);
  return s + ", working " + formatBytes(working) + ")";
}

MemoryEstimate estimateMemory(const SceneDesc& scene) {
  MemoryEstimate e;
  const Plan jobPlan = plan(scene, scene.render);
  const bool raster = jobPlan.mode == RenderMode::Raster;
  const std::uint64_t pixels = std::uint64_t(scene.film.width) * std::uint64_t(scene.film.height);

  // The film: 48 bytes a pixel, and the sums of squares raster passes need (Film::bytesPerPixel).
  const Film probe(1, 1, raster ? Film::Variance::Keep : Film::Variance::Off);
  e.film = pixels * probe.bytesPerPixel() + 2 * std::min(pixels, kPreviewPixels) * 3 * sizeof(float);
  // A job that denoises (the plan decides): the film's sums of squares and feature layers (RenderSession
  // makeFilm), the denoiser's planes at this size, and the denoised final and preview images.
  if (jobPlan.denoise.enabled) {
    Film denoising(1, 1, Film::Variance::Keep);
    denoising.keepFeatures();
    e.features = pixels * (denoising.bytesPerPixel() - probe.bytesPerPixel()) +
                 Denoiser::estimateBytes(scene.film.width, scene.film.height, scene.render.threads) +
                 2 * pixels * 3 * sizeof(float);
  }

  std::uint64_t triangles = 0, spheres = 0, vertices = 0;
  for (const ShapeDesc& s : scene.shapes) {
    e.geometry += meshBytes(s.mesh) + sizeof(ShapeDesc);
    triangles += s.mesh.triangleCount();
    vertices += s.mesh.positions.size();
    spheres += s.type == ShapeType::Sphere;
  }
  if (raster) {
    const Camera camera(scene.camera, scene.film.width, scene.film.height);
    for (const ShapeDesc& s : scene.shapes) {
      if (s.type != ShapeType::Sphere) continue;
      const SphereTessellation t = sphereTessellation(camera, s);
      vertices += std::uint64_t(t.nLon + 1) * std::uint64_t(t.nLat + 1);
      triangles += 2 * std::uint64_t(t.nLon) * std::uint64_t(t.nLat);
    }
    std::uint64_t maps = 0;
    for (const LightDesc& l : scene.lights)
      if (l.shadows && l.type != LightType::Environment) maps += l.type == LightType::Point ? 6 : 1;
    const std::uint64_t side = std::uint64_t(std::max(1, scene.render.shadow_map_size));
    e.accel = vertices * kRasterBytesPerVertex + triangles * kRasterBytesPerTriangle + maps * side * side * sizeof(float);
  } else {
    e.accel = triangles * kBvhBytesPerTriangle + spheres * kBvhBytesPerSphere;
  }

  // Each file once per decoding, as TextureCache shares them.
  std::map<std::pair<std::filesystem::path, int>, std::uint64_t> files;
  for (const MaterialDesc& m : scene.materials)
    for (const ColorDesc* d : imageSources(m)) {
      const auto key = std::make_pair(d->file.lexically_normal(), int(d->data) + 2 * int(d->channels));
      if (files.count(key)) continue;
      files[key] = textureBytes(*d, d == &m.normal_map);
    }
  for (const auto& [key, bytes] : files) e.textures += bytes;

  // Per render thread: the tile's counters and the kernels' scratch; raster: the tile's MSAA samples.
  const std::uint64_t threads = std::uint64_t(resolveThreadCount(scene.render.threads));
  e.working = threads * (1u << 20);
  if (raster) e.working += threads * 64 * 64 * std::uint64_t(std::max(1, scene.render.msaa)) * 32;
  return e;
}

}  // namespace lucent
