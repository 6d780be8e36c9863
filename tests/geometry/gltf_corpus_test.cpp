// Replays tests/fuzz/corpus/gltf/ through importGltf as the fuzzer runs it (tests/fuzz/GltfFuzzFolder.h):
// every input imports or throws lucent::Error, never crashes (this test also runs under ASan), and the
// inputs written to be refused are refused for their reason.
#include <catch2/catch.hpp>

#include <random>

#include "renderer/core/Error.h"
#include "renderer/geometry/AssetResolver.h"
#include "renderer/geometry/MeshImport.h"
#include "tests/fuzz/GltfFuzzFolder.h"

using namespace lucent;
namespace fs = std::filesystem;

TEST_CASE("gltf: the fuzz corpus imports or fails cleanly", "[gltf][fuzz]") {
  const fs::path corpus = fs::path(LUCENT_TEST_DATA_DIR) / ".." / "fuzz" / "corpus" / "gltf";
  REQUIRE(fs::is_directory(corpus));
  std::random_device rd;
  const fs::path dir = fs::temp_directory_path() / ("lucent-gltf-corpus-" + std::to_string(rd()));
  fuzz::writeGltfSideFiles(dir);
  const FolderResolver files(dir);
  std::map<std::string, std::string> outcome;  // file -> "" (imported) or the error
  for (const auto& entry : fs::directory_iterator(corpus)) {
    fs::copy_file(entry.path(), dir / "model.gltf", fs::copy_options::overwrite_existing);
    const std::string name = entry.path().filename().string();
    try {
      const ImportedScene s = importGltf(files, "model.gltf");
      for (const ImportedMesh& m : s.meshes)
        for (std::uint32_t i : m.mesh.indices) REQUIRE(i < m.mesh.positions.size());
      outcome[name] = "";
    } catch (const Error& e) {
      outcome[name] = e.what();
    }
  }
  fs::remove_all(dir);
  REQUIRE(outcome.size() >= 8);
  for (const char* ok : {"external_files.gltf", "image_datauri.gltf", "image_in_view.glb", "lights_camera.gltf",
                         "normal_map.glb", "strip_mirrored.gltf"}) {
    INFO(ok << ": " << outcome.at(ok));
    CHECK(outcome.at(ok).empty());
  }
  CHECK_THAT(outcome.at("image_view_past_end.gltf"), Catch::Contains("run past the end of buffer 0"));
  CHECK_THAT(outcome.at("uri_escapes.gltf"), Catch::Contains("outside the scene's folder"));
}
