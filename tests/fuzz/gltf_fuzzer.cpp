// libFuzzer target over importGltf (glTF JSON and GLB through tinygltf, with Lucent's checks of buffers,
// views and URIs before tinygltf reads them). The input is written as model.gltf into a private folder
// (GltfFuzzFolder.h: beside it buffer.bin and image.png, which inputs may reference) and imported through
// a FolderResolver confined to that folder, as the scene parser does. Contract: the importer either
// returns meshes whose indices are all in range and whose materials exist, or throws lucent::Error
// (SceneError for references that do not resolve); never a crash, a sanitizer report or a read outside
// the folder.
#include <unistd.h>

#include <cstddef>
#include <cstdint>
#include <cstdlib>
#include <filesystem>
#include <fstream>

#include "GltfFuzzFolder.h"
#include "renderer/core/Error.h"
#include "renderer/geometry/AssetResolver.h"
#include "renderer/geometry/MeshImport.h"

namespace {

const std::filesystem::path& workDir() {
  static const std::filesystem::path dir = [] {
    auto d = std::filesystem::temp_directory_path() / ("lucent-gltf-fuzz-" + std::to_string(::getpid()));
    lucent::fuzz::writeGltfSideFiles(d);
    return d;
  }();
  return dir;
}

}  // namespace

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  std::ofstream(workDir() / "model.gltf", std::ios::binary | std::ios::trunc)
      .write(reinterpret_cast<const char*>(data), std::streamsize(size));
  static const lucent::FolderResolver files(workDir());
  try {
    const lucent::ImportedScene scene = lucent::importGltf(files, "model.gltf");
    for (const auto& m : scene.meshes) {
      for (auto i : m.mesh.indices)
        if (i >= m.mesh.positions.size()) std::abort();  // an index out of range escaped the importer
      if (m.material >= static_cast<int>(scene.materials.size())) std::abort();
      if (!m.mesh.normals.empty() && m.mesh.normals.size() != m.mesh.positions.size()) std::abort();
      if (!m.mesh.uvs.empty() && m.mesh.uvs.size() != m.mesh.positions.size()) std::abort();
    }
  } catch (const lucent::Error&) {
  }
  return 0;
}
