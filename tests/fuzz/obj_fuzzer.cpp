// libFuzzer target over importObj (OBJ + MTL through tinyobjloader). The input is split at the first
// "\n#MTL\n" line into an OBJ file and its material library (model.mtl), both written to a private
// temporary folder, and imported through a FolderResolver confined to that folder, as the scene parser
// does. Contract: the importer either returns meshes whose indices are all in range, or throws
// lucent::Error (SceneError for references that do not resolve).
#include <unistd.h>

#include <cstddef>
#include <cstdint>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <string>
#include <string_view>

#include "renderer/core/Error.h"
#include "renderer/geometry/AssetResolver.h"
#include "renderer/geometry/MeshImport.h"

namespace {

const std::filesystem::path& workDir() {
  static const std::filesystem::path dir = [] {
    auto d = std::filesystem::temp_directory_path() / ("lucent-obj-fuzz-" + std::to_string(::getpid()));
    std::filesystem::create_directories(d);
    return d;
  }();
  return dir;
}

}  // namespace

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  const std::string_view input(reinterpret_cast<const char*>(data), size);
  const auto split = input.find("\n#MTL\n");
  const std::string_view obj = input.substr(0, split);
  const std::string_view mtl = split == std::string_view::npos ? std::string_view() : input.substr(split + 6);
  const auto objPath = workDir() / "model.obj";
  std::ofstream(objPath, std::ios::binary | std::ios::trunc).write(obj.data(), std::streamsize(obj.size()));
  std::ofstream(workDir() / "model.mtl", std::ios::binary | std::ios::trunc).write(mtl.data(), std::streamsize(mtl.size()));
  try {
    static const lucent::FolderResolver files(workDir());
    const lucent::ImportedScene scene = lucent::importObj(files, "model.obj");
    for (const auto& m : scene.meshes) {
      for (auto i : m.mesh.indices)
        if (i >= m.mesh.positions.size()) std::abort();  // an index out of range escaped the importer
      if (m.material >= static_cast<int>(scene.materials.size())) std::abort();
    }
  } catch (const lucent::Error&) {
  }
  return 0;
}
