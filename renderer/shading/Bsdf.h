#pragma once
// BSDFs in the local shading frame (normal = +z). A Bsdf is a small value (tagged lobe set), built per
// hit from a material and its textures; no heap allocation per hit. Two-sided: callers flip the frame so
// that wo.z >= 0 for opaque materials; dielectrics see the true side (wo.z < 0 = inside).
#include <cstdint>
#include <optional>

#include "renderer/core/Math.h"
#include "renderer/scene/SceneDesc.h"

namespace lucent {

enum BsdfFlags : std::uint8_t {
  kBsdfReflection = 1,
  kBsdfTransmission = 2,
  kBsdfDiffuse = 4,
  kBsdfGlossy = 8,
  kBsdfSpecular = 16,
};

struct BsdfSample {
  Color f{0.f};      // BSDF value (for specular lobes: the delta's weight, so f*|cos|/pdf is the throughput)
  Vec3 wi{0.f};      // sampled incident direction, local frame
  float pdf = 0.f;   // solid-angle density (for specular: the discrete probability of the lobe)
  std::uint8_t flags = 0;
  float eta = 1.f;   // relative ior crossed (transmission), for radiance scaling / RR
  bool isSpecular() const { return flags & kBsdfSpecular; }
  bool isTransmission() const { return flags & kBsdfTransmission; }
};

class Bsdf {
public:
  // Parameters already resolved at the hit (textures evaluated).
  static Bsdf diffuse(Color albedo);
  static Bsdf blinnPhong(Color kd, Color ks, float exponent);
  static Bsdf mirror(Color albedo);
  static Bsdf dielectric(float ior);
  static Bsdf microfacet(Color albedo, float roughness, float metallic);

  Color eval(const Vec3& wo, const Vec3& wi) const;  // f(wo, wi); zero for specular lobes
  float pdf(const Vec3& wo, const Vec3& wi) const;   // zero for specular lobes
  // uc picks a lobe, u samples it. nullopt when the sample carries no energy.
  std::optional<BsdfSample> sample(const Vec3& wo, float uc, const Vec2& u) const;

  std::uint8_t flags() const { return flags_; }
  bool hasNonSpecular() const { return flags_ & (kBsdfDiffuse | kBsdfGlossy); }
  bool isPureSpecular() const { return (flags_ & kBsdfSpecular) && !hasNonSpecular(); }
  MaterialType type() const { return type_; }
  // Parameters for Blinn-Phong approximations (raster, Whitted).
  Color diffuseColor() const { return kd_; }
  Color specularColor() const { return ks_; }
  float exponent() const { return exponent_; }
  float ior() const { return ior_; }
  float alpha() const { return alpha_; }

private:
  MaterialType type_ = MaterialType::Diffuse;
  std::uint8_t flags_ = 0;
  Color kd_{0.f};      // diffuse albedo / phong kd / mirror albedo / microfacet base colour
  Color ks_{0.f};      // phong ks / microfacet F0
  float exponent_ = 0.f;
  float ior_ = 1.5f;
  float alpha_ = 0.f;  // GGX alpha = roughness^2
  float metallic_ = 0.f;
};

}  // namespace lucent
