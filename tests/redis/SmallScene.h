#pragma once
// A small, real scene for the Redis tests that render (a floor, a red sphere, an emitting sphere and a
// point light; path mode, depth 4): noisy enough that the order of additions shows in the bits.
#include <string>

namespace lucent::test {

inline std::string smallScene(int width, int height, int spp, int seed) {
  // Built by append: GCC 12 warns falsely (-Wrestrict) on chains of std::string operator+.
  std::string s = R"({"film": {"width": )";
  s += std::to_string(width);
  s += R"(, "height": )";
  s += std::to_string(height);
  s += R"(}, "render": {"mode": "path", "max_depth": 4, "spp": )";
  s += std::to_string(spp);
  s += R"(, "seed": )";
  s += std::to_string(seed);
  s += R"(},
  "camera": {"type": "perspective", "position": [0, 1, 4], "look_at": [0, 0.7, 0], "fov_y": 45},
  "materials": {
    "white": {"type": "diffuse", "albedo": [0.8, 0.8, 0.8]},
    "red": {"type": "diffuse", "albedo": [0.8, 0.2, 0.1]},
    "lamp": {"type": "diffuse", "albedo": [0, 0, 0], "emission": [6, 6, 6]}
  },
  "shapes": [
    {"type": "mesh", "positions": [-3,0,-3, 3,0,-3, 3,0,3, -3,0,3], "indices": [0,1,2, 0,2,3], "material": "white"},
    {"type": "sphere", "center": [0, 0.7, 0], "radius": 0.7, "material": "red"},
    {"type": "sphere", "center": [0, 3, 0], "radius": 0.5, "material": "lamp"}
  ],
  "lights": [{"type": "point", "position": [2, 4, 2], "intensity": [20, 20, 20]}]
})";
  return s;
}

}  // namespace lucent::test
