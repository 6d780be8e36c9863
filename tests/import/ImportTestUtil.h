#pragma once
// Rendering a scene document end to end for the import tests: parse (with a base folder), render to a
// fixed spp, read pixel means; optionally write a PNG to look at (LUCENT_TEST_PNG_DIR).
#include <cstdlib>
#include <filesystem>
#include <memory>
#include <string>

#include "renderer/image/ImageIO.h"
#include "renderer/render/Render.h"
#include "renderer/scene/SceneParser.h"

namespace lucent::test {

inline std::filesystem::path dataDir() { return std::filesystem::path(LUCENT_TEST_DATA_DIR); }

struct Rendered {
  Image image;
  Color at(int x, int y) const { return image.at(x, y); }
};

inline Rendered renderDoc(const std::string& doc, const std::filesystem::path& base, const std::string& pngName = "") {
  ParseOptions opt;
  opt.base_dir = base;
  auto scene = std::make_shared<const SceneDesc>(parseScene(doc, opt));
  RenderSession session(scene);
  StopToken stop;
  render(session, {}, stop);
  Rendered r{session.film().resolve()};
  if (const char* dir = std::getenv("LUCENT_TEST_PNG_DIR"); dir && !pngName.empty())
    writeImageAtomic(std::filesystem::path(dir) / (pngName + ".png"), r.image);
  return r;
}

}  // namespace lucent::test
