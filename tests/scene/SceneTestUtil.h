#pragma once
// Helpers shared by the scene tests: a temporary folder that removes itself, and parse shortcuts.
#include <filesystem>
#include <fstream>
#include <random>
#include <string>

#include "renderer/core/Error.h"
#include "renderer/scene/SceneParser.h"

namespace lucent::test {

class TempDir {
public:
  TempDir() {
    std::random_device rd;
    path_ = std::filesystem::temp_directory_path() / ("lucent-scene-" + std::to_string(rd()) + std::to_string(rd()));
    std::filesystem::create_directories(path_);
  }
  ~TempDir() {
    std::error_code ec;
    std::filesystem::remove_all(path_, ec);
  }
  TempDir(const TempDir&) = delete;
  TempDir& operator=(const TempDir&) = delete;
  const std::filesystem::path& path() const { return path_; }
  std::filesystem::path write(const std::string& name, const std::string& content) const {
    const auto p = path_ / name;
    std::filesystem::create_directories(p.parent_path());
    std::ofstream(p, std::ios::binary) << content;
    return p;
  }

private:
  std::filesystem::path path_;
};

inline std::filesystem::path sourceDir() { return LUCENT_SOURCE_DIR; }
inline std::filesystem::path scenesDir() { return sourceDir() / "scenes"; }

inline SceneDesc parseIn(const std::string& json, const std::filesystem::path& base, bool loadAssets = true,
                         ParseLimits limits = {}) {
  ParseOptions o;
  o.base_dir = base;
  o.load_assets = loadAssets;
  o.limits = limits;
  return parseScene(json, o);
}

}  // namespace lucent::test
