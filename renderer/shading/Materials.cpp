#include "renderer/shading/Materials.h"

#include "renderer/shading/NormalMap.h"

#include "renderer/core/Half.h"

namespace lucent {

namespace {

// Grey: one channel (a grey file, or an RGB file of equal channels, kept as one at load), or float
// texels (an image built in memory) equal in every channel.
bool isGrey(const MipMap& mip) {
  if (mip.channels() == 1) return true;
  if (mip.format() != MipMap::Format::Float) return false;
  const Image img = mip.decodeLevel(0);
  for (std::size_t k = 0; k + 2 < img.rgb.size(); k += 3)
    if (img.rgb[k] != img.rgb[k + 1] || img.rgb[k] != img.rgb[k + 2]) return false;
  return !img.rgb.empty();
}

}  // namespace

// Central differences of the height (the image repeats, as textures do by default), in units of one
// texel: the slope is the height change per texel (the convention of GIMP's and xNormal's height-to-
// normal filters), which the material's normal_scale (OBJ -bm, glTF normalTexture.scale) multiplies at
// shading like any normal map's x and y. +x is +u; +y is up in the image (row 0 is its top), as
// applyNormalMap reads them.
Image heightToNormalMap(const Image& height) {
  const int w = height.width, h = height.height;
  Image out = Image::make(w, h);
  auto at = [&](int x, int y) { return height.rgb[3 * (std::size_t((y % h + h) % h) * w + std::size_t((x % w + w) % w))]; };
  for (int y = 0; y < h; ++y)
    for (int x = 0; x < w; ++x) {
      const float gx = 0.5f * (at(x + 1, y) - at(x - 1, y));  // dh per texel towards +u
      const float gy = 0.5f * (at(x, y - 1) - at(x, y + 1));  // dh per texel towards the image's top
      const Vec3 n = glm::normalize(Vec3(-gx, -gy, 1.f));
      out.set(x, y, 0.5f * n + Vec3(0.5f));
    }
  return out;
}

TexelImage heightToNormalMap(const MipMap& height) {
  const int w = height.width(0), h = height.height(0);
  TexelImage out;
  out.width = w;
  out.height = h;
  out.channels = 3;
  out.f16.resize(3 * std::size_t(w) * std::size_t(h));
  const auto at = [&](int x, int y) { return height.texel(0, x, y).x; };  // repeat-wrapped
  for (int y = 0; y < h; ++y)
    for (int x = 0; x < w; ++x) {
      const float gx = 0.5f * (at(x + 1, y) - at(x - 1, y));
      const float gy = 0.5f * (at(x, y - 1) - at(x, y + 1));
      const Vec3 n = 0.5f * glm::normalize(Vec3(-gx, -gy, 1.f)) + Vec3(0.5f);
      std::uint16_t* p = &out.f16[3 * (std::size_t(y) * std::size_t(w) + std::size_t(x))];
      p[0] = floatToHalf(n.x), p[1] = floatToHalf(n.y), p[2] = floatToHalf(n.z);
    }
  return out;
}

std::vector<const ColorDesc*> imageSources(const MaterialDesc& m) {
  // The slots the MaterialSet constructor fills, in its order.
  std::vector<const ColorDesc*> out;
  const auto add = [&](const ColorDesc& d) {
    if (d.kind == ColorDesc::Kind::Image) out.push_back(&d);
  };
  if (m.type != MaterialType::Dielectric) add(m.type == MaterialType::Phong ? m.kd : m.albedo);
  if (m.type == MaterialType::Microfacet) add(m.metallic_roughness);
  if (m.type == MaterialType::Phong) add(m.ks_texture);
  if (m.isEmissive()) add(m.emission_texture);
  if (m.isAlphaTested() && m.alpha.isTexture()) add(m.alpha);
  if (m.normal_map.isTexture() && m.type != MaterialType::Dielectric) add(m.normal_map);
  return out;
}

MaterialSet::MaterialSet(const SceneDesc& scene, MemoryBudget* budget)
    : descs_(&scene.materials), cache_(budget, scene.render.threads) {
  // Every image the loop below loads, decoded at once on every thread.
  std::vector<const ColorDesc*> images;
  for (const MaterialDesc& m : *descs_)
    for (const ColorDesc* d : imageSources(m)) images.push_back(d);
  cache_.preload(images);
  textures_.resize(descs_->size());
  for (std::size_t i = 0; i < descs_->size(); ++i) {
    const MaterialDesc& m = (*descs_)[i];
    const ColorDesc& c = m.type == MaterialType::Phong ? m.kd : m.albedo;
    // Dielectrics have no colour parameter: do not load (or fail on) a texture nobody looks up.
    if (m.type != MaterialType::Dielectric) textures_[i].albedo = makeTexture(c, cache_);
    if (m.type == MaterialType::Microfacet) textures_[i].metallicRoughness = makeTexture(m.metallic_roughness, cache_);
    if (m.type == MaterialType::Phong) textures_[i].ks = makeTexture(m.ks_texture, cache_);
    if (m.isEmissive()) textures_[i].emission = makeTexture(m.emission_texture, cache_);
    if (m.isAlphaTested() && m.alpha.isTexture()) textures_[i].alpha = makeTexture(m.alpha, cache_);
    if (m.normal_map.isTexture() && m.type != MaterialType::Dielectric) {
      std::unique_ptr<Texture> t = makeTexture(m.normal_map, cache_);
      // A grey image is a height (bump) map, not a normal map: decoded as one it would tilt every
      // normal towards (1, 1, 1). It becomes the normal map of the surface it describes instead.
      const MipMap* mip = t ? t->mipMap() : nullptr;
      if (mip && isGrey(*mip)) {
        // The normal map of a height map is new texels (3 halves each): charged like a file's.
        const std::size_t bytes = MipMap::storageBytes(mip->width(0), mip->height(0), 3, MipMap::Format::Half);
        if (budget) budget->charge(bytes, "normal map of " + m.normal_map.file.filename().string());
        textures_[i].normal = std::make_unique<ImageTexture>(
            std::make_shared<const MipMap>(heightToNormalMap(*mip), scene.render.threads), m.normal_map);
      } else
        textures_[i].normal = std::move(t);
    }
  }
  constant_.resize(descs_->size());
  for (std::size_t i = 0; i < descs_->size(); ++i) {
    const Slots& t = textures_[i];
    if (t.albedo || t.metallicRoughness || t.ks) continue;
    Counters none;  // no texture is sampled
    constant_[i] = bsdf(int(i), Vec2(0.f), UvDerivatives{}, none);
  }
}

Color MaterialSet::emission(int material, Vec2 uv, const UvDerivatives& d, Counters& counters) const {
  const Color& e = (*descs_)[material].emission;
  if (const Texture* t = textures_[material].emission.get()) {
    counters.add(Counters::texture_samples);
    return e * t->evaluate(uv, d);
  }
  return e;
}

Vec3 MaterialSet::mappedNormal(int material, Vec2 uv, const UvDerivatives& d, const Vec3& n, const Vec3& ng,
                               const Vec4& tangent, Counters& counters) const {
  const Texture* t = textures_[material].normal.get();
  if (!t) return n;
  counters.add(Counters::texture_samples);
  const Color c = t->evaluate(uv, d);
  return applyNormalMap(2.f * c - Vec3(1.f), (*descs_)[material].normal_scale, n, ng, tangent);
}

float MaterialSet::alpha(int material, Vec2 uv) const {
  const MaterialDesc& m = (*descs_)[material];
  if (const Texture* t = textures_[material].alpha.get()) return t->evaluate(uv, UvDerivatives{}, TextureFilter::Bilinear).x;
  return m.alpha.value.x;
}

bool MaterialSet::covered(int material, Vec2 uv, float u) const {
  const MaterialDesc& m = (*descs_)[material];
  switch (m.alpha_mode) {
    case AlphaMode::Opaque: return true;
    case AlphaMode::Mask: return alpha(material, uv) >= m.alpha_cutoff;
    case AlphaMode::Blend: return u < alpha(material, uv);
  }
  return true;
}

bool MaterialSet::anyTextures() const {
  for (const Slots& s : textures_)
    if (s.albedo || s.metallicRoughness || s.normal || s.emission || s.ks) return true;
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

Bsdf MaterialSet::bsdf(int material, Vec2 uv, const UvDerivatives& d, Counters& counters, const Color& tint) const {
  // The same value as below (tint 1 multiplies exactly) for an untextured material.
  // (An entry stays empty until the constructor has built it from the switch below.)
  if (constant_[material] && tint == Color(1.f)) return *constant_[material];
  const MaterialDesc& m = (*descs_)[material];
  switch (m.type) {
    case MaterialType::Diffuse: return Bsdf::diffuse(tint * albedo(material, uv, d, counters));
    case MaterialType::Phong: {
      Color ks = m.ks;
      if (const Texture* t = textures_[material].ks.get()) {
        counters.add(Counters::texture_samples);
        ks = glm::clamp(t->evaluate(uv, d), Color(0.f), Color(1.f));
      }
      return Bsdf::blinnPhong(tint * albedo(material, uv, d, counters), ks, m.shininess);
    }
    case MaterialType::Mirror: return Bsdf::mirror(tint * albedo(material, uv, d, counters));
    case MaterialType::Dielectric: return Bsdf::dielectric(m.ior);
    case MaterialType::Microfacet: {
      float roughness = m.roughness, metallic = m.metallic;
      if (const Texture* t = textures_[material].metallicRoughness.get()) {
        counters.add(Counters::texture_samples);
        const Color mr = t->evaluate(uv, d);  // glTF: G = roughness, B = metalness (linear)
        roughness *= mr.y;
        metallic *= mr.z;
      }
      MicrofacetParams p;
      p.base = tint * albedo(material, uv, d, counters);
      p.roughness = roughness;
      p.metallic = metallic;
      p.ior = m.ior;
      p.specular = m.specular;
      p.specularColor = m.specular_color;
      p.transmission = m.transmission;
      p.clearcoat = m.clearcoat;
      p.clearcoatRoughness = m.clearcoat_roughness;
      return Bsdf::microfacet(p);
    }
  }
  return Bsdf::diffuse(Color(0.f));
}

}  // namespace lucent
