#pragma once
// The effect plan (issue "simulate only the effects a scene calls for"): computed once per job from the
// SceneDesc, visible in --stats and the job status, handed to the kernels.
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
  kCount
};

std::string_view effectName(Effect e);  // CONTRACT §4 names: "direct_lighting", "shadows", ...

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
  std::vector<Effect> effects() const;
};

// Full = every effect on (PlanMode::Full), for comparison with the default automatic plan.
Plan plan(const SceneDesc& scene, const RenderSettings& settings);

}  // namespace lucent
