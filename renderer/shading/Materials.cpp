#include "renderer/shading/Materials.h"

namespace lucent {

MaterialSet::MaterialSet(const SceneDesc& scene) : descs_(&scene.materials) {
  textures_.resize(descs_->size());
  for (std::size_t i = 0; i < descs_->size(); ++i) {
    const MaterialDesc& m = (*descs_)[i];
    const ColorDesc& c = m.type == MaterialType::Phong ? m.kd : m.albedo;
    // Dielectrics have no colour parameter: do not load (or fail on) a texture nobody looks up.
    if (m.type != MaterialType::Dielectric) textures_[i].albedo = makeTexture(c, cache_);
    if (m.type == MaterialType::Microfacet) textures_[i].metallicRoughness = makeTexture(m.metallic_roughness, cache_);
  }
}

bool MaterialSet::anyTextures() const {
  for (const Slots& s : textures_)
    if (s.albedo || s.metallicRoughness) return true;
  return false;
}

Color MaterialSet::albedo(int material, Vec2 uv, const UvDerivatives& d, Counters& counters) const {
  const MaterialDesc& m = (*descs_)[material];
  if (const Texture* t = textures_[material].albedo.get()) {
    counters.add(Counters::texture_samples);
    return t->evaluate(uv, d);
  }
  return m.type == MaterialType::Phong ? m.kd.value : m.albedo.value;
}

Bsdf MaterialSet::bsdf(int material, Vec2 uv, const UvDerivatives& d, Counters& counters) const {
  const MaterialDesc& m = (*descs_)[material];
  switch (m.type) {
    case MaterialType::Diffuse: return Bsdf::diffuse(albedo(material, uv, d, counters));
    case MaterialType::Phong: return Bsdf::blinnPhong(albedo(material, uv, d, counters), m.ks, m.shininess);
    case MaterialType::Mirror: return Bsdf::mirror(albedo(material, uv, d, counters));
    case MaterialType::Dielectric: return Bsdf::dielectric(m.ior);
    case MaterialType::Microfacet: {
      float roughness = m.roughness, metallic = m.metallic;
      if (const Texture* t = textures_[material].metallicRoughness.get()) {
        counters.add(Counters::texture_samples);
        const Color mr = t->evaluate(uv, d);  // glTF: G = roughness, B = metalness (linear)
        roughness *= mr.y;
        metallic *= mr.z;
      }
      return Bsdf::microfacet(albedo(material, uv, d, counters), roughness, metallic);
    }
  }
  return Bsdf::diffuse(Color(0.f));
}

}  // namespace lucent
