#include "server/jobs/SceneManifest.h"

#include <nlohmann/json.hpp>
#include <set>

#include "server/assets/BlobStore.h"

namespace lucent::server {

std::map<std::string, std::string> sceneManifest(std::string_view scene) {
  std::map<std::string, std::string> out;
  if (scene.find("\"assets\"") == std::string_view::npos) return out;
  const nlohmann::json::parser_callback_t keepAssets = [](int depth, nlohmann::json::parse_event_t ev,
                                                          nlohmann::json& parsed) {
    if (depth == 1 && ev == nlohmann::json::parse_event_t::key) return parsed == "assets";
    return true;
  };
  const nlohmann::json doc = nlohmann::json::parse(scene, keepAssets, /*allow_exceptions=*/false);
  if (!doc.is_object() || !doc.contains("assets") || !doc["assets"].is_object()) return out;
  for (const auto& [name, value] : doc["assets"].items()) {
    if (!value.is_string()) continue;
    const std::string& v = value.get_ref<const std::string&>();
    if (v.rfind("sha256:", 0) != 0 || !isBlobDigest(std::string_view(v).substr(7))) continue;
    out.emplace(name, v.substr(7));
  }
  return out;
}

std::vector<std::string> sceneManifestDigests(std::string_view scene) {
  std::set<std::string> digests;
  for (const auto& [name, digest] : sceneManifest(scene)) digests.insert(digest);
  return {digests.begin(), digests.end()};
}

}  // namespace lucent::server
