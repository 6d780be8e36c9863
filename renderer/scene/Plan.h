#pragma once
// The effect plan (issue "simulate only the effects a scene calls for"): computed once per job from the
// SceneDesc by render/plan() (declared in render/Render.h), visible in --stats and the job status, and
// handed to the kernels. The type lives here so trace/ and raster/ can take it without depending upward.
#include <string>
#include <string_view>
#include <vector>

#include "renderer/scene/SceneDesc.h"

namespace lucent {

enum class Effect {
  DirectLighting,
  Shadows,
  Indirect,
  SpecularReflection,
  Refraction,
  Glossy,
  Textures,
  Environment,
  AreaLights,
  Antialiasing,
  ShadowMaps,
  SoftShadows,
  AlphaTest,  // cut-outs and stochastic transparency (alpha MASK / BLEND, MTL d / map_d)
  Clearcoat,  // extension: a clear-coat layer (KHR_materials_clearcoat, microfacet "clearcoat")
  kCount
};

// CONTRACT §4 names.
inline std::string_view effectName(Effect e) {
  static constexpr std::string_view names[] = {
      "direct_lighting", "shadows",  "indirect",    "specular_reflection", "refraction", "glossy",
      "textures",        "environment", "area_lights", "antialiasing",     "shadow_maps", "soft_shadows",
      "alpha_test",      "clearcoat"};
  return names[static_cast<int>(e)];
}

struct Plan {
  struct Skip {
    Effect effect;
    std::string reason;
  };
  bool enabled[static_cast<int>(Effect::kCount)] = {};
  std::vector<Skip> skipped;
  RenderMode mode = RenderMode::Path;  // resolved (never Auto)
  std::string mode_reason;             // why `auto` chose this mode (empty otherwise)

  bool has(Effect e) const { return enabled[static_cast<int>(e)]; }
  std::vector<Effect> effects() const {
    std::vector<Effect> out;
    for (int i = 0; i < static_cast<int>(Effect::kCount); ++i)
      if (enabled[i]) out.push_back(static_cast<Effect>(i));
    return out;
  }
};

}  // namespace lucent
