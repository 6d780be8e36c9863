#pragma once
// The scene's materials with their textures, prepared once per job. Resolves a material at a surface
// point into a Bsdf, counting texture lookups.
#include <memory>
#include <vector>

#include "renderer/core/Counters.h"
#include "renderer/shading/Bsdf.h"
#include "renderer/shading/Texture.h"

namespace lucent {

class MaterialSet {
public:
  explicit MaterialSet(const SceneDesc& scene);
  Bsdf bsdf(int material, Vec2 uv, const UvDerivatives& d, Counters& counters) const;
  const MaterialDesc& desc(int material) const { return (*descs_)[material]; }
  Color emission(int material) const { return (*descs_)[material].emission; }
  bool anyTextures() const;
  std::size_t size() const { return descs_->size(); }

private:
  const std::vector<MaterialDesc>* descs_;
  struct Slots {
    std::unique_ptr<Texture> albedo;  // albedo or kd
  };
  std::vector<Slots> textures_;
};

}  // namespace lucent
