#pragma once
// Textures with their mip chains, built once per job and shared by the path tracer and the rasterizer.
#include <memory>
#include <vector>

#include "renderer/core/Counters.h"
#include "renderer/core/Math.h"
#include "renderer/scene/SceneDesc.h"

namespace lucent {

// Screen-space derivatives of the uv coordinates at a lookup, in uv units per pixel. All zero (the
// default) means "no footprint": trilinear falls back to the finest level.
struct UvDerivatives {
  Vec2 dUVdx{0.f};
  Vec2 dUVdy{0.f};
};

class Texture {
public:
  virtual ~Texture() = default;
  // Filtered colour at uv (wrapping: repeat). `filter` is the texture's own unless overridden.
  virtual Color evaluate(Vec2 uv, const UvDerivatives& d) const = 0;
};

// Builds the texture for a colour parameter; constant colours give nullptr (callers use the value).
std::unique_ptr<Texture> makeTexture(const ColorDesc& desc);

// Image texture with a mip chain (box-filtered 2x2 reduction, non-power-of-two handled).
class MipMap;

}  // namespace lucent
