// The scene parser's materials: the document's own, colours and textures, and materials found in
// imported OBJ/glTF files, checked like the document's.
#include "renderer/scene/Parser.h"

namespace lucent::parse {

// A colour parameter: an RGB triple in [0, 1], an image texture or a checker.
ColorDesc Parser::parseColor(const json& j, const std::string& ptr) {
  ColorDesc c;
  if (j.is_array()) {
    c.kind = ColorDesc::Kind::Constant;
    c.value = readColor(j, ptr, 0.f, 1.f, "reflectance");
    return c;
  }
  if (!j.is_object()) fail(ptr, "expected an RGB triple or a texture object, got " + typeName(j));
  Obj o(j, ptr, "texture");
  o.allow({"file", "checker", "filter"});
  if (const json* f = o.find("filter")) c.filter = readEnum(*f, o.ptr("filter"), "texture filter", kFilters);
  const json* file = o.find("file");
  const json* checker = o.find("checker");
  if (file && checker) fail(ptr, "a texture has either 'file' or 'checker', not both");
  if (!file && !checker) fail(ptr, "a texture needs 'file' or 'checker'");
  if (file) {
    c.kind = ColorDesc::Kind::Image;
    FileRef f = resolveFile(*file, o.ptr("file"), opt_.load_assets);
    c.file = std::move(f.path);
    c.name = std::move(f.name);
    countTexture(c.name, o.ptr("file"));
  } else {
    c.kind = ColorDesc::Kind::Checker;
    Obj k(*checker, o.ptr("checker"), "checker");
    k.allow({"scale", "a", "b"});
    c.checker_scale = k.getFloat("scale", c.checker_scale);
    if (!(c.checker_scale > 0.f)) fail(k.ptr("scale"), "checker scale must be > 0, got " + fmt(c.checker_scale));
    if (const json* a = k.find("a")) c.checker_a = readColor(*a, k.ptr("a"), 0.f, 1.f, "reflectance");
    if (const json* b = k.find("b")) c.checker_b = readColor(*b, k.ptr("b"), 0.f, 1.f, "reflectance");
  }
  return c;
}

void Parser::parseMaterials(const json& j, const std::string& ptr) {
  if (!j.is_object()) fail(ptr, "expected an object of named materials, got " + typeName(j));
  for (const auto& [name, value] : j.items()) {
    const std::string mptr = at(ptr, name);
    if (name.empty()) fail(mptr, "material names must not be empty");
    MaterialDesc m = parseMaterial(value, mptr);
    m.name = name;
    materialIndex_[name] = static_cast<int>(desc_.materials.size());
    desc_.materials.push_back(std::move(m));
  }
}

MaterialDesc Parser::parseMaterial(const json& j, const std::string& ptr) {
  Obj o(j, ptr, "material");
  MaterialDesc m;
  if (!j.contains("type"))
    fail(at(ptr, "type"), "missing required field 'type' in material; valid types: " +
                              joinNames({"diffuse", "phong", "mirror", "dielectric", "microfacet"}));
  m.type = readEnum(j["type"], at(ptr, "type"), "material type", kMaterials);
  switch (m.type) {
    case MaterialType::Diffuse:
    case MaterialType::Mirror: o.allow({"type", "albedo", "emission", "two_sided"}); break;
    case MaterialType::Phong: o.allow({"type", "kd", "ks", "shininess", "emission", "two_sided"}); break;
    case MaterialType::Dielectric: o.allow({"type", "ior", "emission", "two_sided"}); break;
    case MaterialType::Microfacet:
      o.allow({"type", "albedo", "roughness", "metallic", "ior", "specular", "specular_color", "transmission",
               "clearcoat", "clearcoat_roughness", "emission", "two_sided"});
      break;
  }
  if (m.type == MaterialType::Diffuse || m.type == MaterialType::Mirror || m.type == MaterialType::Microfacet) {
    if (const json* a = o.find("albedo")) m.albedo = parseColor(*a, o.ptr("albedo"));
  }
  if (m.type == MaterialType::Phong) {
    if (const json* kd = o.find("kd")) m.kd = parseColor(*kd, o.ptr("kd"));
    if (const json* ks = o.find("ks")) m.ks = readColor(*ks, o.ptr("ks"), 0.f, 1.f, "reflectance");
    m.shininess = o.getFloat("shininess", m.shininess);
    if (!(m.shininess >= 0.f)) fail(o.ptr("shininess"), "shininess must be >= 0, got " + fmt(m.shininess));
  }
  if (m.type == MaterialType::Dielectric) {
    m.ior = o.getFloat("ior", m.ior);
    if (!(m.ior > 0.f)) fail(o.ptr("ior"), "ior must be > 0, got " + fmt(m.ior));
  }
  if (m.type == MaterialType::Microfacet) {
    m.roughness = o.getFloat("roughness", m.roughness);
    if (!(m.roughness >= 0.f && m.roughness <= 1.f))
      fail(o.ptr("roughness"), "roughness must be in [0, 1], got " + fmt(m.roughness));
    m.metallic = o.getFloat("metallic", m.metallic);
    if (!(m.metallic >= 0.f && m.metallic <= 1.f))
      fail(o.ptr("metallic"), "metallic must be in [0, 1], got " + fmt(m.metallic));
    // The glTF extensions' parameters (docs/scene-format.md): KHR_materials_ior, _specular,
    // _transmission, _clearcoat.
    m.ior = o.getFloat("ior", m.ior);
    if (!(m.ior >= 1.f && m.ior <= 1e4f)) fail(o.ptr("ior"), "ior must be in [1, 10000], got " + fmt(m.ior));
    auto unit = [&](const char* key, float& v) {
      v = o.getFloat(key, v);
      if (!(v >= 0.f && v <= 1.f)) fail(o.ptr(key), std::string(key) + " must be in [0, 1], got " + fmt(v));
    };
    unit("specular", m.specular);
    unit("transmission", m.transmission);
    unit("clearcoat", m.clearcoat);
    unit("clearcoat_roughness", m.clearcoat_roughness);
    if (const json* c = o.find("specular_color"))
      m.specular_color = readColor(*c, o.ptr("specular_color"), 0.f, 1e4f, "specular colour");
  }
  if (const json* e = o.find("emission")) m.emission = readColor(*e, o.ptr("emission"), 0.f, FLT_MAX, "emission");
  m.two_sided = o.getBool("two_sided", m.two_sided);
  return m;
}

// An imported file's texture: its image (a file inside the scene's folder, or embedded bytes), sampler
// and uv transform.
template <class Bad>
ColorDesc Parser::importTexture(const ImportedTexture& t, const std::string& filePtr, const Bad& bad) {
  ColorDesc c;
  c.kind = ColorDesc::Kind::Image;
  // Imported models are usually seen at many scales: trilinear, unless the sampler says nearest.
  c.filter = t.nearest ? TextureFilter::Nearest : TextureFilter::Trilinear;
  c.uv_transform = t.uv_transform;
  auto wrap = [](ImportedTexture::Wrap w) {
    return w == ImportedTexture::Wrap::Clamp ? TextureWrap::Clamp
           : w == ImportedTexture::Wrap::Mirror ? TextureWrap::Mirror : TextureWrap::Repeat;
  };
  c.wrap_u = wrap(t.wrap_u);
  c.wrap_v = wrap(t.wrap_v);
  for (int i = 0; i < 3; ++i)
    for (int j = 0; j < 3; ++j)
      if (!std::isfinite(t.uv_transform[i][j])) bad("texture transform is not finite");
  if (t.image.embedded()) {
    // Bytes inside the model file: bounded like a file of their own, decoded from memory.
    if (t.image.bytes->size() > limits::kMaxAssetBytes)
      fail(filePtr, "embedded image '" + t.image.name + "' is larger than " +
                        std::to_string(limits::kMaxAssetBytes) + " bytes", Kind::TooLarge);
    c.file = t.image.file;
    c.bytes = t.image.bytes;
  } else {
    if (!t.image.invalid.empty()) bad(t.image.invalid);
    c.file = locate(t.image.name, filePtr, "texture of the file: ");
  }
  c.name = t.image.name;
  countTexture(c.name, filePtr);
  return c;
}

// A material found in an OBJ/glTF file, checked like a document's own (errors at the file pointer).
int Parser::importMaterial(const ImportedMaterial& im, int index, const std::string& shapePtr, const std::string& filePtr) {
  // Unnamed materials (common in glTF) are named by their index in the file.
  const std::string name = shapePtr + "/" + (im.name.empty() ? "material" + std::to_string(index) : im.name);
  auto bad = [&](const std::string& what) { fail(filePtr, "material '" + im.name + "' in the file: " + what); };
  auto checkColor = [&](const Color& c, float hi, const char* what) {
    for (int i = 0; i < 3; ++i)
      if (!std::isfinite(c[i]) || c[i] < 0.f || c[i] > hi)
        bad(std::string(what) + " component " + fmt(c[i]) +
            (hi > 1.f ? " is negative or not finite" : " is outside [0, 1]"));
  };
  MaterialDesc m;
  m.name = name;
  checkColor(im.base_color, 1.f, "base colour");
  checkColor(im.emission, FLT_MAX, "emission");
  ColorDesc base;
  base.value = im.base_color;
  if (!im.base_color_texture.empty()) {
    base = importTexture(im.base_color_texture, filePtr, bad);
    // glTF: baseColorFactor x texture. MTL: map_Kd replaces Kd, as Blender's importer reads it (its
    // exporter writes Kd 0.8 next to a map_Kd, which a product would darken by a fifth).
    if (im.is_pbr) base.factor = im.base_color;
    base.value = im.base_color;
  }
  if (im.special == ImportedMaterial::Special::Glass) {
    if (!(im.ior > 0.f) || !std::isfinite(im.ior)) bad("Ni " + fmt(im.ior) + " must be > 0");
    m.type = MaterialType::Dielectric;
    m.ior = im.ior;
  } else if (im.special == ImportedMaterial::Special::Mirror) {
    checkColor(im.specular, 1.f, "specular colour");
    m.type = MaterialType::Mirror;
    // The reflectance is Ks; an exporter that wrote illum 3 without Ks means a plain mirror of Kd.
    if (maxComponent(im.specular) > 0.f) base = ColorDesc{ColorDesc::Kind::Constant, im.specular};
    m.albedo = base;
  } else if (im.is_pbr) {
    if (!(im.roughness >= 0.f && im.roughness <= 1.f)) bad("roughness " + fmt(im.roughness) + " is outside [0, 1]");
    if (!(im.metallic >= 0.f && im.metallic <= 1.f)) bad("metallic " + fmt(im.metallic) + " is outside [0, 1]");
    m.type = MaterialType::Microfacet;
    m.albedo = base;
    m.roughness = im.roughness;
    m.metallic = im.metallic;
    // glTF's material extensions (the importer checked their ranges).
    // (An MTL's Ni below 1, which exporters write for "unset", keeps glTF's default.)
    m.ior = im.ior >= 1.f && std::isfinite(im.ior) ? std::min(im.ior, 1e4f) : 1.5f;
    m.specular = std::clamp(im.specular_factor, 0.f, 1.f);
    m.specular_color = glm::max(im.specular_color, Color(0.f));
    m.transmission = std::clamp(im.transmission, 0.f, 1.f);
    m.clearcoat = std::clamp(im.clearcoat, 0.f, 1.f);
    m.clearcoat_roughness = std::clamp(im.clearcoat_roughness, 0.f, 1.f);
    if (!im.metallic_roughness_texture.empty()) {
      m.metallic_roughness = importTexture(im.metallic_roughness_texture, filePtr, bad);
      m.metallic_roughness.data = true;  // linear data, not colour
    }
  } else if ((maxComponent(im.specular) > 0.f || !im.specular_texture.empty()) && im.shininess > 0.f) {
    checkColor(im.specular, 1.f, "specular colour");
    if (!std::isfinite(im.shininess)) bad("shininess is not finite");
    m.type = MaterialType::Phong;
    m.kd = base;
    m.ks = im.specular;
    m.shininess = im.shininess;
    if (!im.specular_texture.empty()) m.ks_texture = importTexture(im.specular_texture, filePtr, bad);
  } else {
    m.type = MaterialType::Diffuse;
    m.albedo = base;
  }
  m.emission = im.emission;
  if (!im.emission_texture.empty() && m.isEmissive()) m.emission_texture = importTexture(im.emission_texture, filePtr, bad);
  if (!im.normal_texture.empty() && m.type != MaterialType::Dielectric) {
    if (!std::isfinite(im.normal_scale)) bad("normal map scale is not finite");
    m.normal_map = importTexture(im.normal_texture, filePtr, bad);
    m.normal_map.data = true;  // linear vectors, not colour
    m.normal_scale = im.normal_scale;
  }
  if (im.alpha_mode != ImportedMaterial::Alpha::Opaque) {
    if (!std::isfinite(im.alpha_cutoff)) bad("alpha cutoff is not finite");
    m.alpha_mode = im.alpha_mode == ImportedMaterial::Alpha::Mask ? AlphaMode::Mask : AlphaMode::Blend;
    m.alpha_cutoff = im.alpha_cutoff;
    m.alpha.value = Color(im.alpha);
    if (!im.alpha_texture.empty()) {
      m.alpha = importTexture(im.alpha_texture, filePtr, bad);
      m.alpha.data = true;
      m.alpha.channels = im.alpha_from_grey ? ImageChannels::AlphaOrGrey : ImageChannels::Alpha;
      m.alpha.factor = Color(im.alpha);
      m.alpha.value = Color(im.alpha);
    }
    // Fully covered everywhere (alpha 1, no texture): nothing to test.
    if (!m.alpha.isTexture() && (m.alpha_mode == AlphaMode::Blend ? im.alpha >= 1.f : im.alpha >= im.alpha_cutoff))
      m.alpha_mode = AlphaMode::Opaque;
  }
  desc_.materials.push_back(std::move(m));
  return static_cast<int>(desc_.materials.size()) - 1;
}

int Parser::lookupMaterial(const json& j, const std::string& ptr) {
  const std::string& name = readString(j, ptr);
  auto it = materialIndex_.find(name);
  if (it == materialIndex_.end()) {
    std::string known;
    for (const auto& [n, i] : materialIndex_) {
      if (known.size() > 200) {
        known += ", ...";
        break;
      }
      known += (known.empty() ? "" : ", ") + n;
    }
    fail(ptr,
         "unknown material '" + name + "'" + (known.empty() ? "; no materials are defined" : "; defined: " + known));
  }
  return it->second;
}

}  // namespace lucent::parse
