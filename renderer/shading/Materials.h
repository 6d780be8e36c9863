#pragma once
// The scene's materials with their textures, prepared once per job. Resolves a material at a surface
// point into a Bsdf, counting texture lookups. Each image file is read and mip-mapped once per job
// (shared TextureCache), and the same MaterialSet serves the path tracer and the rasterizer.
#include <memory>
#include <optional>
#include <vector>

#include "renderer/core/Counters.h"
#include "renderer/shading/Bsdf.h"
#include "renderer/shading/Texture.h"

namespace lucent {

// The tangent-space normal map (encoded 0.5 n + 0.5) of a height map given as a grey image; used for
// OBJ map_Bump/bump and glTF normal textures that are grey (a height map), so they shade as bumps.
Image heightToNormalMap(const Image& height);
// The same from level 0 of a grey mip chain, as halves (no float copy of the height map on the way).
TexelImage heightToNormalMap(const MipMap& height);

// The image parameters of a material that MaterialSet loads (constants and checkers are among them and
// load nothing): what the memory estimate reads the headers of, and what MaterialSet preloads.
std::vector<const ColorDesc*> imageSources(const MaterialDesc& m);

class MaterialSet {
public:
  // Keeps a pointer to scene.materials: the scene must outlive the MaterialSet. Throws Error when a
  // texture file cannot be read, SceneError(OverMemoryBudget) when the texels pass `budget`. The files
  // are decoded in parallel on the scene's render threads.
  explicit MaterialSet(const SceneDesc& scene, MemoryBudget* budget = nullptr);
  // `tint` multiplies the colour parameter (vertex colours, glTF COLOR_0).
  Bsdf bsdf(int material, Vec2 uv, const UvDerivatives& d, Counters& counters, const Color& tint = Color(1.f)) const;
  // The Bsdf bsdf() returns for an untextured material (tint 1), built once per job; nullptr for a
  // textured one. The kernels shade through it without copying the Bsdf.
  const Bsdf* constantBsdf(int material) const { return constant_[material] ? &*constant_[material] : nullptr; }
  const MaterialDesc& desc(int material) const { return (*descs_)[material]; }
  Color emission(int material) const { return (*descs_)[material].emission; }
  // The emitted radiance at uv: `emission` times the emissive texture (if any).
  Color emission(int material, Vec2 uv, const UvDerivatives& d, Counters& counters) const;
  bool hasEmissionTexture(int material) const { return textures_[material].emission != nullptr; }
  const Texture* emissionTexture(int material) const { return textures_[material].emission.get(); }

  // Normal maps (shading/NormalMap.h). A normal-map file whose texels are all grey is a height map: it
  // is turned into the normal map of its surface at load (heightToNormalMap).
  bool hasNormalMap(int material) const { return textures_[material].normal != nullptr; }
  // The mapped normal at uv for the interpolated normal n, geometric normal ng and tangent frame.
  Vec3 mappedNormal(int material, Vec2 uv, const UvDerivatives& d, const Vec3& n, const Vec3& ng, const Vec4& tangent,
                    Counters& counters) const;

  // Coverage (alpha_mode Mask / Blend): alpha at uv (bilinear on the finest level, so the cut-out edge
  // is the same in every mode and at every distance), and whether a surface point is present.
  bool isAlphaTested(int material) const { return (*descs_)[material].isAlphaTested(); }
  float alpha(int material, Vec2 uv) const;
  // Mask: alpha >= cutoff. Blend: u < alpha, u a uniform number of the caller's (a hash of the ray).
  bool covered(int material, Vec2 uv, float u) const;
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
    std::unique_ptr<Texture> normal;             // tangent-space normal map (linear)
    std::unique_ptr<Texture> alpha;              // coverage (alpha channel replicated)
    std::unique_ptr<Texture> emission;           // multiplies the emission
    std::unique_ptr<Texture> ks;                 // phong: replaces ks (MTL map_Ks)
  };
  std::vector<Slots> textures_;
  // The Bsdf of each material whose parameters are all constants, built once (empty for a textured
  // one): an untextured hit then costs a copy instead of the switch and the lookups.
  std::vector<std::optional<Bsdf>> constant_;
  TextureCache cache_;
};

}  // namespace lucent
