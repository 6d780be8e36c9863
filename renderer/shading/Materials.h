#pragma once
// The scene's materials with their textures, prepared once per job. Resolves a material at a surface
// point into a Bsdf, counting texture lookups. Each image file is read and mip-mapped once per job
// (shared TextureCache), and the same MaterialSet serves the path tracer and the rasterizer.
#include <memory>
#include <vector>

#include "renderer/core/Counters.h"
#include "renderer/shading/Bsdf.h"
#include "renderer/shading/Texture.h"

namespace lucent {

class MaterialSet {
public:
  // Keeps a pointer to scene.materials: the scene must outlive the MaterialSet. Throws Error when a
  // texture file cannot be read.
  explicit MaterialSet(const SceneDesc& scene);
  Bsdf bsdf(int material, Vec2 uv, const UvDerivatives& d, Counters& counters) const;
  const MaterialDesc& desc(int material) const { return (*descs_)[material]; }
  Color emission(int material) const { return (*descs_)[material].emission; }
  bool anyTextures() const;
  std::size_t size() const { return descs_->size(); }

  // The colour parameter (albedo, or kd for phong) at uv: textured or constant. Counts a texture
  // lookup when a texture is sampled.
  Color albedo(int material, Vec2 uv, const UvDerivatives& d, Counters& counters) const;
  // The texture of that parameter, nullptr when it is a constant (raster: filter experiments, mips).
  const Texture* albedoTexture(int material) const { return textures_[material].albedo.get(); }

private:
  const std::vector<MaterialDesc>* descs_;
  struct Slots {
    std::unique_ptr<Texture> albedo;  // albedo or kd
    std::unique_ptr<Texture> metallicRoughness;  // microfacet: B = metallic, G = roughness
  };
  std::vector<Slots> textures_;
  TextureCache cache_;
};

}  // namespace lucent
