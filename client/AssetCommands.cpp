// `lucent assets SCENE.json`: every file a scene references, with the files those reference (OBJ -> MTL
// -> textures, glTF -> buffers and images), found by the parser's own walk (sceneFiles), so the list is
// exactly what a server resolving the scene's "assets" manifest will look up.
#include <cstdio>
#include <filesystem>
#include <nlohmann/json.hpp>
#include <system_error>

#include "client/Commands.h"
#include "renderer/scene/SceneParser.h"

namespace lucent::cli {

int runAssets(const std::string& scene, bool asJson) {
  const std::vector<SceneFile> files = sceneFiles(scene);
  nlohmann::json list = nlohmann::json::array();
  std::uintmax_t total = 0;
  for (const SceneFile& f : files) {
    std::error_code ec;
    const std::uintmax_t bytes = std::filesystem::file_size(f.path, ec);
    total += bytes;
    if (asJson) list.push_back({{"name", f.name}, {"bytes", bytes}, {"path", f.path.string()}});
    else std::printf("%12ju  %s\n", bytes, f.name.c_str());
  }
  if (asJson)
    std::printf("%s\n", nlohmann::json{{"files", list}, {"bytes", total}}
                            .dump(2, ' ', false, nlohmann::json::error_handler_t::replace)
                            .c_str());
  else
    std::printf("%12ju  (%zu files)\n", total, files.size());
  return 0;
}

}  // namespace lucent::cli
