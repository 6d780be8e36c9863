// glTF 2.0 import (.gltf and .glb) through tinygltf: the meshes of the default scene with their node
// transforms applied, PBR metallic-roughness materials with their normal, emissive and coverage
// (alphaMode) parts and the ior, specular, transmission and clear-coat extensions, TANGENT and COLOR_0 vertex attributes, and the KHR_lights_punctual lights and the
// cameras the nodes place.
//
// Debian's libtinygltf ships the parser compiled, so this file only includes the declarations. Images
// are never decoded here: the texture system loads base-colour textures by path, so a no-op image
// callback keeps import fast and independent of image formats.
#include <tiny_gltf.h>

#include <array>
#include <cstring>
#include <fstream>
#include <functional>
#include <string>
#include <system_error>

#include "renderer/core/Error.h"
#include "renderer/core/Limits.h"
#include "renderer/geometry/AssetResolver.h"
#include "renderer/geometry/GltfFiles.h"
#include "renderer/geometry/MeshImport.h"

namespace lucent {

namespace {

using DMat4 = glm::dmat4;

[[noreturn]] void fail(const std::filesystem::path& file, const std::string& what) {
  throw Error("glTF " + file.generic_string() + ": " + what);
}

std::string readModel(const std::filesystem::path& path, const std::string& name) {
  std::error_code ec;
  const auto size = std::filesystem::file_size(path, ec);
  if (ec) throw Error("glTF " + name + ": cannot read: " + ec.message());
  if (size > limits::kMaxAssetBytes)
    throw SceneError("", "glTF " + name + " is larger than " + std::to_string(limits::kMaxAssetBytes) + " bytes",
                     SceneError::Kind::TooLarge);
  std::ifstream in(path, std::ios::binary);
  std::string bytes(static_cast<std::size_t>(size), '\0');
  in.read(bytes.data(), static_cast<std::streamsize>(size));
  if (!in || static_cast<std::uintmax_t>(in.gcount()) != size) throw Error("glTF " + name + ": short read");
  return bytes;
}

// Images are not decoded here (the texture system decodes them once per job, with the project's image
// library). tinygltf hands this callback the bytes of data: URIs, external files and buffer views alike;
// only a data: URI's bytes exist nowhere else (at the call its uri is still empty and it has no buffer
// view), so only those are kept, undecoded, in image->image. Buffer-view images are read from the
// buffer later, with bounds checks; external files by path.
bool keepEmbeddedImageBytes(tinygltf::Image* image, const int, std::string*, std::string*, int, int,
                            const unsigned char* bytes, int size, void*) {
  if (image->uri.empty() && image->bufferView < 0 && bytes && size > 0) {
    image->image.assign(bytes, bytes + size);
    image->as_is = true;  // marks "image holds encoded file bytes"
  }
  return true;
}

int componentCount(int type) {
  switch (type) {
    case TINYGLTF_TYPE_SCALAR: return 1;
    case TINYGLTF_TYPE_VEC2: return 2;
    case TINYGLTF_TYPE_VEC3: return 3;
    case TINYGLTF_TYPE_VEC4: return 4;
    default: return 0;
  }
}

int componentBytes(int componentType) {
  switch (componentType) {
    case TINYGLTF_COMPONENT_TYPE_BYTE:
    case TINYGLTF_COMPONENT_TYPE_UNSIGNED_BYTE: return 1;
    case TINYGLTF_COMPONENT_TYPE_SHORT:
    case TINYGLTF_COMPONENT_TYPE_UNSIGNED_SHORT: return 2;
    case TINYGLTF_COMPONENT_TYPE_INT:
    case TINYGLTF_COMPONENT_TYPE_UNSIGNED_INT:
    case TINYGLTF_COMPONENT_TYPE_FLOAT: return 4;
    default: return 0;
  }
}

class Reader {
public:
  Reader(const tinygltf::Model& model, const std::filesystem::path& file) : m_(model), file_(file) {}

  // The raw bytes of element i of an accessor, validated against its buffer view and buffer. Returns
  // nullptr for an accessor without a buffer view (the spec says: all zeros).
  struct View {
    const unsigned char* base = nullptr;
    std::size_t stride = 0;
    std::size_t count = 0;
    int components = 0;
    int componentType = 0;
    bool normalized = false;
  };

  View view(int accessorIndex, const char* what) const {
    if (accessorIndex < 0 || std::size_t(accessorIndex) >= m_.accessors.size())
      fail(file_, std::string(what) + ": accessor " + std::to_string(accessorIndex) + " does not exist");
    const tinygltf::Accessor& a = m_.accessors[std::size_t(accessorIndex)];
    const std::string where = std::string(what) + " (accessor " + std::to_string(accessorIndex) + ")";
    if (a.sparse.isSparse) fail(file_, where + ": sparse accessors are not supported");
    View v;
    v.count = a.count;
    v.components = componentCount(a.type);
    v.componentType = a.componentType;
    v.normalized = a.normalized;
    const int cb = componentBytes(a.componentType);
    if (v.components == 0 || cb == 0) fail(file_, where + ": unsupported accessor type or component type");
    if (a.bufferView < 0) {
      // All zeros by the spec. Its size is not bounded by any buffer, so bound it here.
      if (v.count > limits::kMaxTriangles * 3) fail(file_, where + ": accessor without a buffer view is too large");
      return v;
    }
    if (std::size_t(a.bufferView) >= m_.bufferViews.size()) fail(file_, where + ": buffer view does not exist");
    const tinygltf::BufferView& bv = m_.bufferViews[std::size_t(a.bufferView)];
    if (bv.buffer < 0 || std::size_t(bv.buffer) >= m_.buffers.size()) fail(file_, where + ": buffer does not exist");
    const tinygltf::Buffer& b = m_.buffers[std::size_t(bv.buffer)];
    if (bv.byteOffset > b.data.size() || bv.byteLength > b.data.size() - bv.byteOffset)
      fail(file_, where + ": buffer view runs past the end of its buffer");
    const std::size_t elem = std::size_t(cb) * std::size_t(v.components);
    v.stride = bv.byteStride ? bv.byteStride : elem;
    if (v.stride < elem) fail(file_, where + ": byteStride is smaller than one element");
    if (v.count > 0) {
      const std::size_t last = a.byteOffset + v.stride * (v.count - 1) + elem;
      if (a.byteOffset > bv.byteLength || (v.count - 1) > (bv.byteLength / v.stride) || last > bv.byteLength)
        fail(file_, where + ": accessor runs past the end of its buffer view");
    }
    v.base = b.data.data() + bv.byteOffset + a.byteOffset;
    return v;
  }

  // Component c of element i as a float, with glTF's normalized-integer rules (§3.11).
  static float component(const View& v, std::size_t i, int c) {
    if (!v.base) return 0.f;
    const unsigned char* p = v.base + i * v.stride + std::size_t(c) * std::size_t(componentBytes(v.componentType));
    switch (v.componentType) {
      case TINYGLTF_COMPONENT_TYPE_FLOAT: {
        float f;
        std::memcpy(&f, p, 4);
        return f;
      }
      case TINYGLTF_COMPONENT_TYPE_UNSIGNED_BYTE: return v.normalized ? float(*p) / 255.f : float(*p);
      case TINYGLTF_COMPONENT_TYPE_BYTE: {
        const auto s = std::int8_t(*p);
        return v.normalized ? std::max(float(s) / 127.f, -1.f) : float(s);
      }
      case TINYGLTF_COMPONENT_TYPE_UNSIGNED_SHORT: {
        std::uint16_t u;
        std::memcpy(&u, p, 2);
        return v.normalized ? float(u) / 65535.f : float(u);
      }
      case TINYGLTF_COMPONENT_TYPE_SHORT: {
        std::int16_t s;
        std::memcpy(&s, p, 2);
        return v.normalized ? std::max(float(s) / 32767.f, -1.f) : float(s);
      }
      case TINYGLTF_COMPONENT_TYPE_UNSIGNED_INT: {
        std::uint32_t u;
        std::memcpy(&u, p, 4);
        return float(u);
      }
      default: return 0.f;
    }
  }

  template <int N>
  std::vector<glm::vec<N, float>> readVec(int accessorIndex, const char* what) const {
    const View v = view(accessorIndex, what);
    if (v.components != N)
      fail(file_, std::string(what) + ": expected " + std::to_string(N) + " components, the accessor has " +
                      std::to_string(v.components));
    std::vector<glm::vec<N, float>> out(v.count);
    for (std::size_t i = 0; i < v.count; ++i)
      for (int c = 0; c < N; ++c) out[i][c] = component(v, i, c);
    return out;
  }

  std::vector<std::uint32_t> readIndices(int accessorIndex) const {
    const View v = view(accessorIndex, "indices");
    if (v.components != 1) fail(file_, "indices: accessor must be SCALAR");
    if (v.componentType != TINYGLTF_COMPONENT_TYPE_UNSIGNED_BYTE &&
        v.componentType != TINYGLTF_COMPONENT_TYPE_UNSIGNED_SHORT &&
        v.componentType != TINYGLTF_COMPONENT_TYPE_UNSIGNED_INT)
      fail(file_, "indices: component type must be an unsigned integer");
    std::vector<std::uint32_t> out(v.count, 0);
    if (!v.base) return out;
    for (std::size_t i = 0; i < v.count; ++i) {
      const unsigned char* p = v.base + i * v.stride;
      if (v.componentType == TINYGLTF_COMPONENT_TYPE_UNSIGNED_BYTE) {
        out[i] = *p;
      } else if (v.componentType == TINYGLTF_COMPONENT_TYPE_UNSIGNED_SHORT) {
        std::uint16_t u;
        std::memcpy(&u, p, 2);
        out[i] = u;
      } else {
        std::memcpy(&out[i], p, 4);
      }
    }
    return out;
  }

private:
  const tinygltf::Model& m_;
  const std::filesystem::path& file_;
};

DMat4 nodeTransform(const tinygltf::Node& n, const std::filesystem::path& file) {
  if (n.matrix.size() == 16) {
    DMat4 m(1.0);
    for (int c = 0; c < 4; ++c)
      for (int r = 0; r < 4; ++r) m[c][r] = n.matrix[std::size_t(c * 4 + r)];  // glTF is column-major too
    return m;
  }
  if (!n.matrix.empty()) fail(file, "node \"" + n.name + "\": matrix must have 16 numbers");
  DMat4 t(1.0), r(1.0), s(1.0);
  if (n.translation.size() == 3) t[3] = glm::dvec4(n.translation[0], n.translation[1], n.translation[2], 1.0);
  if (n.scale.size() == 3) s[0][0] = n.scale[0], s[1][1] = n.scale[1], s[2][2] = n.scale[2];
  if (n.rotation.size() == 4) {
    // Unit quaternion (x, y, z, w) to a rotation matrix; normalized first since files round it.
    double x = n.rotation[0], y = n.rotation[1], z = n.rotation[2], w = n.rotation[3];
    const double len = std::sqrt(x * x + y * y + z * z + w * w);
    if (!(len > 0.0)) fail(file, "node \"" + n.name + "\": rotation quaternion is zero");
    x /= len, y /= len, z /= len, w /= len;
    r[0] = glm::dvec4(1 - 2 * (y * y + z * z), 2 * (x * y + z * w), 2 * (x * z - y * w), 0);
    r[1] = glm::dvec4(2 * (x * y - z * w), 1 - 2 * (x * x + z * z), 2 * (y * z + x * w), 0);
    r[2] = glm::dvec4(2 * (x * z + y * w), 2 * (y * z - x * w), 1 - 2 * (x * x + y * y), 0);
  }
  return t * r * s;
}

Color color3(const std::vector<double>& v, Color fallback) {
  return v.size() >= 3 ? Color(float(v[0]), float(v[1]), float(v[2])) : fallback;
}

// Where a model's images are: their files' logical names (by image index, from scanGltfFiles), and the
// model's path, which with "#image<N>" keys the texture cache for embedded bytes.
struct ModelImages {
  const std::filesystem::path& path;
  const std::vector<std::string>& names;
};

// The image of texture `ti`: a file beside the model (its logical name; the parser locates it when a
// material that is used has it), or the encoded bytes of a buffer view (GLB, as Blender writes it) or a
// data: URI, named "<file>#image<N>".
ImportedImage textureImage(const tinygltf::Model& model, int ti, const std::filesystem::path& file,
                           const ModelImages& images, const std::string& who, std::vector<std::string>& warnings) {
  ImportedImage out;
  if (std::size_t(ti) >= model.textures.size()) fail(file, who + ": texture " + std::to_string(ti) + " does not exist");
  const tinygltf::Texture& tex = model.textures[std::size_t(ti)];
  const int si = tex.source;
  if (si < 0) {
    // Images in KHR_texture_basisu / EXT_texture_webp have no core source; say so.
    warnings.push_back(who + ": texture " + std::to_string(ti) + " has no core image source (only an extension's); ignored");
    return out;
  }
  if (std::size_t(si) >= model.images.size()) fail(file, who + ": image " + std::to_string(si) + " does not exist");
  const tinygltf::Image& img = model.images[std::size_t(si)];
  const std::string name = file.generic_string() + "#image" + std::to_string(si);
  const std::filesystem::path key = std::filesystem::path(images.path).concat("#image" + std::to_string(si));
  if (img.bufferView >= 0) {
    if (std::size_t(img.bufferView) >= model.bufferViews.size())
      fail(file, who + ": image " + std::to_string(si) + ": buffer view does not exist");
    const tinygltf::BufferView& bv = model.bufferViews[std::size_t(img.bufferView)];
    if (bv.buffer < 0 || std::size_t(bv.buffer) >= model.buffers.size())
      fail(file, who + ": image " + std::to_string(si) + ": buffer does not exist");
    const tinygltf::Buffer& b = model.buffers[std::size_t(bv.buffer)];
    if (bv.byteOffset > b.data.size() || bv.byteLength > b.data.size() - bv.byteOffset || bv.byteLength == 0)
      fail(file, who + ": image " + std::to_string(si) + ": buffer view runs past the end of its buffer");
    const auto* p = reinterpret_cast<const char*>(b.data.data() + bv.byteOffset);
    out.bytes = std::make_shared<const std::string>(p, bv.byteLength);
    out.name = name;
    out.file = key;
    return out;
  }
  if (img.as_is && !img.image.empty()) {  // data: URI, kept by keepEmbeddedImageBytes
    out.bytes = std::make_shared<const std::string>(img.image.begin(), img.image.end());
    out.name = name;
    out.file = key;
    return out;
  }
  if (std::size_t(si) >= images.names.size() || images.names[std::size_t(si)].empty())
    fail(file, who + ": image " + std::to_string(si) + " (" + name + ") has neither a file nor readable bytes");
  out.name = images.names[std::size_t(si)];
  return out;
}

// A textureInfo: image, texCoord (KHR_texture_transform may override it), sampler and transform.
ImportedTexture textureInfo(const tinygltf::Model& model, int index, int texCoord, const tinygltf::ExtensionMap& ext,
                            const std::filesystem::path& file, const ModelImages& images, const std::string& who,
                            std::vector<std::string>& warnings) {
  ImportedTexture t;
  t.image = textureImage(model, index, file, images, who, warnings);
  if (t.image.empty()) return t;
  t.texcoord = texCoord;
  const tinygltf::Texture& tex = model.textures[std::size_t(index)];
  if (tex.sampler >= 0) {
    if (std::size_t(tex.sampler) >= model.samplers.size())
      fail(file, who + ": sampler " + std::to_string(tex.sampler) + " does not exist");
    const tinygltf::Sampler& s = model.samplers[std::size_t(tex.sampler)];
    auto wrap = [](int w) {
      return w == TINYGLTF_TEXTURE_WRAP_CLAMP_TO_EDGE     ? ImportedTexture::Wrap::Clamp
             : w == TINYGLTF_TEXTURE_WRAP_MIRRORED_REPEAT ? ImportedTexture::Wrap::Mirror
                                                          : ImportedTexture::Wrap::Repeat;
    };
    t.wrap_u = wrap(s.wrapS);
    t.wrap_v = wrap(s.wrapT);
    t.nearest = s.magFilter == TINYGLTF_TEXTURE_FILTER_NEAREST;
  }
  if (auto it = ext.find("KHR_texture_transform"); it != ext.end()) {
    const tinygltf::Value& v = it->second;
    auto num = [&](const tinygltf::Value& x, double def) { return x.IsNumber() ? x.GetNumberAsDouble() : def; };
    double ox = 0, oy = 0, sx = 1, sy = 1, rot = 0;
    if (v.Has("offset") && v.Get("offset").IsArray() && v.Get("offset").ArrayLen() == 2)
      ox = num(v.Get("offset").Get(0), 0), oy = num(v.Get("offset").Get(1), 0);
    if (v.Has("scale") && v.Get("scale").IsArray() && v.Get("scale").ArrayLen() == 2)
      sx = num(v.Get("scale").Get(0), 1), sy = num(v.Get("scale").Get(1), 1);
    if (v.Has("rotation")) rot = num(v.Get("rotation"), 0);
    if (v.Has("texCoord") && v.Get("texCoord").IsInt()) t.texcoord = v.Get("texCoord").GetNumberAsInt();
    if (!std::isfinite(ox + oy + sx + sy + rot)) fail(file, who + ": KHR_texture_transform has a non-finite value");
    // uv' = T(offset) R(rotation) S(scale) uv; the rotation turns uvs counter-clockwise as seen on the
    // image (v down), i.e. u' = c u + s v, v' = -s u + c v.
    const double c = std::cos(rot), s = std::sin(rot);
    glm::mat3 m(1.f);
    m[0] = glm::vec3(float(c * sx), float(-s * sx), 0.f);
    m[1] = glm::vec3(float(s * sy), float(c * sy), 0.f);
    m[2] = glm::vec3(float(ox), float(oy), 1.f);
    t.uv_transform = m;
  }
  return t;
}

// A number of an extension object, or `def` when absent; a value of the wrong type is an error.
double extNumber(const tinygltf::Value& v, const char* key, double def, const std::filesystem::path& file,
                 const std::string& who) {
  if (!v.Has(key)) return def;
  const tinygltf::Value& x = v.Get(key);
  if (!x.IsNumber()) fail(file, who + "/" + key + ": must be a number");
  const double d = x.GetNumberAsDouble();
  if (!std::isfinite(d)) fail(file, who + "/" + key + ": must be finite");
  return d;
}

// The material extensions Blender's exporter writes that shape the BSDF: KHR_materials_ior, _specular,
// _transmission, _clearcoat (their factors; their textures are listed as ignored), and
// KHR_materials_volume, which is not read (Lucent refracts at every transmissive surface, as Cycles
// does; there is no absorption inside).
void readMaterialExtensions(const tinygltf::Material& src, const std::string& who, ImportedMaterial& m,
                            std::vector<std::string>& warnings, const std::filesystem::path& file) {
  auto ext = [&](const char* name) -> const tinygltf::Value* {
    const auto it = src.extensions.find(name);
    if (it == src.extensions.end()) return nullptr;
    if (!it->second.IsObject()) fail(file, who + "/extensions/" + name + ": must be an object");
    return &it->second;
  };
  auto ignoredTexture = [&](const tinygltf::Value& v, const char* ext, const char* key, const char* used) {
    if (v.Has(key))
      warnings.push_back(who + "/extensions/" + ext + "/" + key + ": ignored (" + used + " is used as a constant)");
  };
  if (const tinygltf::Value* v = ext("KHR_materials_ior")) {
    const std::string w = who + "/extensions/KHR_materials_ior";
    m.ior = float(extNumber(*v, "ior", 1.5, file, w));
    // The extension allows 0 for "F0 = 1" (an ior at infinity): a very large ior is the same.
    if (m.ior == 0.f) m.ior = 1e4f;
    if (!(m.ior >= 1.f)) fail(file, w + "/ior: must be >= 1 (or 0), got " + std::to_string(m.ior));
  }
  if (const tinygltf::Value* v = ext("KHR_materials_specular")) {
    const std::string w = who + "/extensions/KHR_materials_specular";
    m.specular_factor = float(extNumber(*v, "specularFactor", 1.0, file, w));
    if (!(m.specular_factor >= 0.f && m.specular_factor <= 1.f)) fail(file, w + "/specularFactor: must be in [0, 1]");
    if (v->Has("specularColorFactor")) {
      const tinygltf::Value& c = v->Get("specularColorFactor");
      if (!c.IsArray() || c.ArrayLen() != 3) fail(file, w + "/specularColorFactor: must be 3 numbers");
      for (int k = 0; k < 3; ++k) {
        if (!c.Get(k).IsNumber()) fail(file, w + "/specularColorFactor: must be 3 numbers");
        m.specular_color[k] = float(c.Get(k).GetNumberAsDouble());
        if (!(m.specular_color[k] >= 0.f) || !std::isfinite(m.specular_color[k]))
          fail(file, w + "/specularColorFactor: components must be finite and >= 0");
      }
    }
    ignoredTexture(*v, "KHR_materials_specular", "specularTexture", "specularFactor");
    ignoredTexture(*v, "KHR_materials_specular", "specularColorTexture", "specularColorFactor");
  }
  if (const tinygltf::Value* v = ext("KHR_materials_transmission")) {
    const std::string w = who + "/extensions/KHR_materials_transmission";
    m.transmission = float(extNumber(*v, "transmissionFactor", 0.0, file, w));
    if (!(m.transmission >= 0.f && m.transmission <= 1.f)) fail(file, w + "/transmissionFactor: must be in [0, 1]");
    ignoredTexture(*v, "KHR_materials_transmission", "transmissionTexture", "transmissionFactor");
  }
  if (const tinygltf::Value* v = ext("KHR_materials_clearcoat")) {
    const std::string w = who + "/extensions/KHR_materials_clearcoat";
    m.clearcoat = float(extNumber(*v, "clearcoatFactor", 0.0, file, w));
    m.clearcoat_roughness = float(extNumber(*v, "clearcoatRoughnessFactor", 0.0, file, w));
    if (!(m.clearcoat >= 0.f && m.clearcoat <= 1.f)) fail(file, w + "/clearcoatFactor: must be in [0, 1]");
    if (!(m.clearcoat_roughness >= 0.f && m.clearcoat_roughness <= 1.f))
      fail(file, w + "/clearcoatRoughnessFactor: must be in [0, 1]");
    ignoredTexture(*v, "KHR_materials_clearcoat", "clearcoatTexture", "clearcoatFactor");
    ignoredTexture(*v, "KHR_materials_clearcoat", "clearcoatRoughnessTexture", "clearcoatRoughnessFactor");
    if (v->Has("clearcoatNormalTexture"))
      warnings.push_back(who + "/extensions/KHR_materials_clearcoat/clearcoatNormalTexture: ignored (the coat "
                               "shades with the base's normal)");
  }
  if (ext("KHR_materials_volume"))
    warnings.push_back(who + "/extensions/KHR_materials_volume: ignored (a transmissive surface refracts as an "
                             "interface; no thickness, no absorption)");
}

ImportedMaterial convertMaterial(const tinygltf::Model& model, const tinygltf::Material& src, std::size_t index,
                                 const std::filesystem::path& file, const ModelImages& images,
                                 std::vector<std::string>& warnings) {
  ImportedMaterial m;
  m.name = src.name.empty() ? "material" + std::to_string(index) : src.name;
  m.is_pbr = true;
  const tinygltf::PbrMetallicRoughness& pbr = src.pbrMetallicRoughness;
  m.base_color = color3(pbr.baseColorFactor, Color(1.f));
  m.roughness = float(std::clamp(pbr.roughnessFactor, 0.0, 1.0));
  m.metallic = float(std::clamp(pbr.metallicFactor, 0.0, 1.0));
  m.emission = color3(src.emissiveFactor, Color(0.f));
  if (auto it = src.extensions.find("KHR_materials_emissive_strength"); it != src.extensions.end()) {
    if (it->second.Has("emissiveStrength") && it->second.Get("emissiveStrength").IsNumber())
      m.emission *= float(it->second.Get("emissiveStrength").GetNumberAsDouble());
  }
  const std::string who = "/materials/" + std::to_string(index) + " (\"" + m.name + "\")";
  readMaterialExtensions(src, who, m, warnings, file);
  if (src.occlusionTexture.index >= 0)
    warnings.push_back(who + "/occlusionTexture: ignored (a path tracer computes occlusion; baked ambient "
                             "occlusion would darken it twice)");
  // Coverage: the base colour's alpha (factor x texture), as the alphaMode says.
  m.alpha = pbr.baseColorFactor.size() >= 4 ? float(std::clamp(pbr.baseColorFactor[3], 0.0, 1.0)) : 1.f;
  m.alpha_cutoff = float(src.alphaCutoff);
  if (src.alphaMode == "MASK") {
    m.alpha_mode = ImportedMaterial::Alpha::Mask;
  } else if (src.alphaMode == "BLEND") {
    m.alpha_mode = ImportedMaterial::Alpha::Blend;
  } else if (!src.alphaMode.empty() && src.alphaMode != "OPAQUE") {
    warnings.push_back(who + "/alphaMode: unknown mode \"" + src.alphaMode + "\"; the material is opaque");
  }
  if (pbr.baseColorTexture.index >= 0)
    m.base_color_texture = textureInfo(model, pbr.baseColorTexture.index, pbr.baseColorTexture.texCoord,
                                       pbr.baseColorTexture.extensions, file, images,
                                       who + "/pbrMetallicRoughness/baseColorTexture", warnings);
  if (m.alpha_mode != ImportedMaterial::Alpha::Opaque) m.alpha_texture = m.base_color_texture;
  if (pbr.metallicRoughnessTexture.index >= 0)
    m.metallic_roughness_texture =
        textureInfo(model, pbr.metallicRoughnessTexture.index, pbr.metallicRoughnessTexture.texCoord,
                    pbr.metallicRoughnessTexture.extensions, file, images,
                    who + "/pbrMetallicRoughness/metallicRoughnessTexture", warnings);
  if (src.normalTexture.index >= 0) {
    m.normal_texture = textureInfo(model, src.normalTexture.index, src.normalTexture.texCoord,
                                   src.normalTexture.extensions, file, images, who + "/normalTexture", warnings);
    m.normal_scale = float(src.normalTexture.scale);
  }
  if (src.emissiveTexture.index >= 0)
    m.emission_texture = textureInfo(model, src.emissiveTexture.index, src.emissiveTexture.texCoord,
                                     src.emissiveTexture.extensions, file, images, who + "/emissiveTexture", warnings);
  // One uv set per mesh: the base colour texture's, else the first of the others. A texture on another
  // set is looked up at that one, with a warning.
  const std::pair<const ImportedTexture*, const char*> textures[] = {
      {&m.base_color_texture, "/pbrMetallicRoughness/baseColorTexture"},
      {&m.metallic_roughness_texture, "/pbrMetallicRoughness/metallicRoughnessTexture"},
      {&m.normal_texture, "/normalTexture"},
      {&m.emission_texture, "/emissiveTexture"}};
  const ImportedTexture* first = nullptr;
  for (const auto& [t, name] : textures)
    if (!t->empty() && !first) first = t;
  m.uv_set = first ? first->texcoord : 0;
  for (const auto& [t, name] : textures)
    if (!t->empty() && t->texcoord != m.uv_set)
      warnings.push_back(who + name + ": uses TEXCOORD_" + std::to_string(t->texcoord) + " but the material's first texture TEXCOORD_" +
                         std::to_string(m.uv_set) + "; TEXCOORD_" + std::to_string(m.uv_set) + " is used for both");
  return m;
}

std::string lightWho(const tinygltf::Model& model, std::size_t i) {
  const std::string& name = model.lights[i].name;
  return "/extensions/KHR_lights_punctual/lights/" + std::to_string(i) + (name.empty() ? "" : " (\"" + name + "\")");
}

// The lights' own values, once (a light may be placed by several nodes). The extension's ranges:
// intensity >= 0, colour components >= 0, 0 <= innerConeAngle < outerConeAngle <= pi/2 (equal cones are
// accepted: a hard edge).
void validatePunctualLights(const tinygltf::Model& model, const std::filesystem::path& file) {
  for (std::size_t i = 0; i < model.lights.size(); ++i) {
    const tinygltf::Light& l = model.lights[i];
    const std::string who = lightWho(model, i);
    if (l.type != "point" && l.type != "spot" && l.type != "directional")
      fail(file, who + "/type: '" + l.type + "' is not a KHR_lights_punctual type (point, spot, directional)");
    if (!(l.intensity >= 0.0) || !std::isfinite(l.intensity))
      fail(file, who + "/intensity: must be a finite number >= 0");
    if (!l.color.empty() && l.color.size() != 3) fail(file, who + "/color: must have 3 components");
    for (double c : l.color)
      if (!(c >= 0.0) || !std::isfinite(c)) fail(file, who + "/color: components must be finite and >= 0");
    if (!(l.range >= 0.0) || !std::isfinite(l.range)) fail(file, who + "/range: must be a finite number > 0");
    if (l.type == "spot") {
      const double inner = l.spot.innerConeAngle, outer = l.spot.outerConeAngle;
      if (!(outer > 0.0 && outer <= kPi / 2 + 1e-6))
        fail(file, who + "/spot/outerConeAngle: must be in (0, pi/2], got " + std::to_string(outer));
      if (!(inner >= 0.0 && inner <= outer))
        fail(file, who + "/spot/innerConeAngle: must be in [0, outerConeAngle], got " + std::to_string(inner));
    }
  }
}

// What a node places besides a mesh: a camera (the first node using each camera wins) and a
// KHR_lights_punctual light, in the file's world space. Cameras and lights look and shine down the node's
// -Z, with +Y up (glTF 2.0 §3.10, the extension's "Adding Light Instances to Nodes").
void placeCameraAndLight(const tinygltf::Model& model, const tinygltf::Node& node, const DMat4& world,
                         const std::filesystem::path& file, ImportedScene& out) {
  const glm::dmat3 linear(world);
  const glm::dvec3 origin(world[3]);
  const glm::dvec3 minusZ = linear * glm::dvec3(0, 0, -1), plusY = linear * glm::dvec3(0, 1, 0);
  const double zLen = glm::length(minusZ), yLen = glm::length(plusY);
  const std::string nodeWho = "node \"" + node.name + "\"";
  if (node.camera >= 0) {
    if (std::size_t(node.camera) >= model.cameras.size())
      fail(file, nodeWho + ": camera " + std::to_string(node.camera) + " does not exist");
    const bool placed = std::any_of(out.cameras.begin(), out.cameras.end(),
                                    [&](const ImportedCamera& c) { return c.index == node.camera; });
    if (!placed) {
      const tinygltf::Camera& src = model.cameras[std::size_t(node.camera)];
      ImportedCamera c;
      c.index = node.camera;
      c.who = "/cameras/" + std::to_string(node.camera) + (src.name.empty() ? "" : " (\"" + src.name + "\")");
      if (!(zLen > 0.0) || !(yLen > 0.0) || !std::isfinite(zLen + yLen))
        fail(file, nodeWho + ": its transform collapses the camera's axes");
      c.position = origin;
      c.forward = minusZ / zLen;
      c.up = plusY / yLen;
      c.scale = zLen;
      if (src.type == "perspective") {
        c.yfov = src.perspective.yfov;
        c.aspect = src.perspective.aspectRatio;
        c.znear = src.perspective.znear;
        c.zfar = src.perspective.zfar;
      } else if (src.type == "orthographic") {
        c.orthographic = true;
        c.xmag = src.orthographic.xmag;
        c.ymag = src.orthographic.ymag;
        c.znear = src.orthographic.znear;
        c.zfar = src.orthographic.zfar;
      } else {
        fail(file, c.who + "/type: '" + src.type + "' is neither perspective nor orthographic");
      }
      out.cameras.push_back(c);
    }
  }
  const auto ext = node.extensions.find("KHR_lights_punctual");
  if (ext == node.extensions.end()) return;
  const tinygltf::Value& v = ext->second;
  if (!v.IsObject() || !v.Has("light") || !v.Get("light").IsInt())
    fail(file, nodeWho + "/extensions/KHR_lights_punctual: needs an integer 'light'");
  const int li = v.Get("light").GetNumberAsInt();
  if (li < 0 || std::size_t(li) >= model.lights.size())
    fail(file, nodeWho + "/extensions/KHR_lights_punctual/light: light " + std::to_string(li) + " does not exist");
  const tinygltf::Light& src = model.lights[std::size_t(li)];
  ImportedLight l;
  l.who = lightWho(model, std::size_t(li));
  l.type = src.type == "spot" ? ImportedLight::Type::Spot
           : src.type == "directional" ? ImportedLight::Type::Directional
                                       : ImportedLight::Type::Point;
  l.position = origin;
  if (l.type != ImportedLight::Type::Point) {
    if (!(zLen > 0.0) || !std::isfinite(zLen)) fail(file, nodeWho + ": its transform collapses the light's -Z axis");
    l.direction = minusZ / zLen;
  }
  l.intensity = color3(src.color, Color(1.f)) * float(src.intensity);
  l.inner_cone = src.spot.innerConeAngle;
  l.outer_cone = src.spot.outerConeAngle;
  l.range = src.range;
  out.lights.push_back(l);
}

}  // namespace

ImportedScene importGltf(const AssetResolver& files, const std::string& modelName, std::size_t maxDataUriBytes) {
  // Messages name the file by its logical name (a stored blob's path says nothing to the user).
  const std::filesystem::path file(modelName);
  const std::filesystem::path path = files.locate(modelName);
  const std::string bytes = readModel(path, modelName);
  const GltfFiles refs = scanGltfFiles(bytes, files, modelName, maxDataUriBytes);
  tinygltf::TinyGLTF loader;
  loader.SetImageLoader(&keepEmbeddedImageBytes, nullptr);
  loader.SetFsCallbacks(refs.callbacks());
  tinygltf::Model model;
  std::string err, warn;
  // base_dir "": the callbacks are asked for each URI exactly as tinygltf decodes it.
  const bool ok = refs.binary ? loader.LoadBinaryFromMemory(&model, &err, &warn,
                                                            reinterpret_cast<const unsigned char*>(bytes.data()),
                                                            static_cast<unsigned int>(bytes.size()), "")
                              : loader.LoadASCIIFromString(&model, &err, &warn, bytes.data(),
                                                           static_cast<unsigned int>(bytes.size()), "");
  auto trim = [](std::string s) {
    while (!s.empty() && (s.back() == '\n' || s.back() == '\r' || s.back() == ' ')) s.pop_back();
    return s;
  };
  if (!ok) fail(file, trim(err.empty() ? warn : err));
  const ModelImages images{path, refs.imageNames};

  ImportedScene out;
  if (!warn.empty()) out.warnings.push_back("tinygltf: " + trim(warn));
  // Extensions honoured in full. Anything else the file uses is ignored with a warning; one it
  // requires (its content is wrong without it, e.g. Draco-compressed geometry) is an error.
  static const char* kSupported[] = {"KHR_mesh_quantization",      "KHR_materials_emissive_strength",
                                     "KHR_texture_transform",      "KHR_lights_punctual",
                                     "KHR_materials_ior",          "KHR_materials_specular",
                                     "KHR_materials_transmission", "KHR_materials_clearcoat"};
  auto supported = [](const std::string& e) {
    return std::find(std::begin(kSupported), std::end(kSupported), e) != std::end(kSupported);
  };
  for (const std::string& e : model.extensionsRequired)
    if (!supported(e)) fail(file, "/extensionsRequired: requires extension " + e + ", which Lucent does not support");
  for (const std::string& e : model.extensionsUsed)
    if (!supported(e)) out.warnings.push_back("/extensionsUsed: extension " + e + " is not supported; ignored");

  if (!model.animations.empty())
    out.warnings.push_back("/animations: " + std::to_string(model.animations.size()) +
                           " animation(s) ignored (the nodes' rest transforms are imported)");
  // (Cameras placed by a node: whether the document uses one is the parser's to say.)
  validatePunctualLights(model, file);
  for (std::size_t i = 0; i < model.materials.size(); ++i)
    out.materials.push_back(convertMaterial(model, model.materials[i], i, file, images, out.warnings));

  // Roots: the default scene, else the first scene, else (a file without scenes) every node that is
  // nobody's child, so a bare mesh library still imports.
  std::vector<int> roots;
  if (!model.scenes.empty()) {
    const int s = model.defaultScene >= 0 ? model.defaultScene : 0;
    if (std::size_t(s) >= model.scenes.size()) fail(file, "default scene " + std::to_string(s) + " does not exist");
    roots = model.scenes[std::size_t(s)].nodes;
  } else {
    std::vector<char> isChild(model.nodes.size(), 0);
    for (const tinygltf::Node& n : model.nodes)
      for (int c : n.children)
        if (c >= 0 && std::size_t(c) < model.nodes.size()) isChild[std::size_t(c)] = 1;
    for (std::size_t i = 0; i < model.nodes.size(); ++i)
      if (!isChild[i]) roots.push_back(int(i));
  }

  const Reader reader(model, file);
  std::vector<char> onPath(model.nodes.size(), 0);  // cycle guard: glTF node graphs must be trees
  std::function<void(int, const DMat4&)> visit = [&](int ni, const DMat4& parent) {
    if (ni < 0 || std::size_t(ni) >= model.nodes.size()) fail(file, "node " + std::to_string(ni) + " does not exist");
    if (onPath[std::size_t(ni)]) fail(file, "node " + std::to_string(ni) + " is its own ancestor (cycle)");
    onPath[std::size_t(ni)] = 1;
    const tinygltf::Node& node = model.nodes[std::size_t(ni)];
    const DMat4 world = parent * nodeTransform(node, file);
    if (node.mesh >= 0) {
      if (std::size_t(node.mesh) >= model.meshes.size()) fail(file, "mesh " + std::to_string(node.mesh) + " does not exist");
      const tinygltf::Mesh& mesh = model.meshes[std::size_t(node.mesh)];
      const glm::dmat3 linear(world);
      const glm::dmat3 normalMatrix = glm::transpose(glm::inverse(linear));
      const bool flip = glm::determinant(linear) < 0.0;  // mirrored: keep front faces front
      if (node.skin >= 0) out.warnings.push_back("node \"" + node.name + "\": skin ignored (bind pose imported)");
      for (std::size_t pi = 0; pi < mesh.primitives.size(); ++pi) {
        const tinygltf::Primitive& prim = mesh.primitives[pi];
        const std::string who = "mesh \"" + mesh.name + "\" primitive " + std::to_string(pi);
        if (prim.mode != TINYGLTF_MODE_TRIANGLES && prim.mode != TINYGLTF_MODE_TRIANGLE_STRIP &&
            prim.mode != TINYGLTF_MODE_TRIANGLE_FAN) {
          out.warnings.push_back(who + ": mode " + std::to_string(prim.mode) + " (points or lines) skipped");
          continue;
        }
        const auto pos = prim.attributes.find("POSITION");
        if (pos == prim.attributes.end()) fail(file, who + ": no POSITION attribute");
        ImportedMesh im;
        TriangleMesh& tm = im.mesh;
        const std::vector<Vec3> p = reader.readVec<3>(pos->second, "POSITION");
        const std::size_t nv = p.size();
        tm.positions.resize(nv);
        for (std::size_t i = 0; i < nv; ++i) tm.positions[i] = Vec3(world * glm::dvec4(glm::dvec3(p[i]), 1.0));
        if (auto it = prim.attributes.find("NORMAL"); it != prim.attributes.end()) {
          const std::vector<Vec3> n = reader.readVec<3>(it->second, "NORMAL");
          if (n.size() != nv) fail(file, who + ": NORMAL count differs from POSITION count");
          tm.normals.resize(nv);
          for (std::size_t i = 0; i < nv; ++i) {
            const glm::dvec3 wn = normalMatrix * glm::dvec3(n[i]);
            const double len = glm::length(wn);
            tm.normals[i] = len > 0.0 ? Vec3(wn / len) : Vec3(0.f, 0.f, 1.f);
          }
        }
        // The uv set the material's textures use (TEXCOORD_0 without a material).
        const int uvSet = prim.material >= 0 && std::size_t(prim.material) < out.materials.size()
                              ? out.materials[std::size_t(prim.material)].uv_set
                              : 0;
        const std::string uvName = "TEXCOORD_" + std::to_string(uvSet);
        if (auto it = prim.attributes.find(uvName); it != prim.attributes.end()) {
          tm.uvs = reader.readVec<2>(it->second, uvName.c_str());  // glTF's uv origin is the image's top-left, like ours
          if (tm.uvs.size() != nv) fail(file, who + ": " + uvName + " count differs from POSITION count");
        } else if (uvSet != 0) {
          fail(file, who + ": its material's textures use " + uvName + ", which the primitive does not have");
        }
        if (!prim.targets.empty())
          out.warnings.push_back("/meshes/" + std::to_string(node.mesh) + "/primitives/" + std::to_string(pi) +
                                 "/targets: morph targets ignored (the base shape is imported)");
        // TANGENT (xyz a direction on the surface: transformed by the linear part, not the normal
        // matrix; a mirroring node flips the bitangent, so w flips with it).
        if (auto it = prim.attributes.find("TANGENT"); it != prim.attributes.end() && !tm.normals.empty()) {
          const std::vector<Vec4> t = reader.readVec<4>(it->second, "TANGENT");
          if (t.size() != nv) fail(file, who + ": TANGENT count differs from POSITION count");
          tm.tangents.resize(nv);
          for (std::size_t i = 0; i < nv; ++i) {
            const glm::dvec3 wt = linear * glm::dvec3(Vec3(t[i]));
            const float w = (t[i].w < 0.f) != flip ? -1.f : 1.f;
            tm.tangents[i] = isFinite(Vec3(wt)) ? Vec4(Vec3(wt), w) : Vec4(0.f, 0.f, 0.f, w);
          }
        }
        // COLOR_0: RGB or RGBA (float or normalized integers), linear; it multiplies the base colour.
        // Its alpha is not read (coverage comes from the material).
        if (auto it = prim.attributes.find("COLOR_0"); it != prim.attributes.end()) {
          const Reader::View v = reader.view(it->second, "COLOR_0");
          if (v.components != 3 && v.components != 4) fail(file, who + ": COLOR_0 must be VEC3 or VEC4");
          if (v.count != nv) fail(file, who + ": COLOR_0 count differs from POSITION count");
          tm.colors.resize(nv);
          for (std::size_t i = 0; i < nv; ++i)
            for (int c = 0; c < 3; ++c) {
              const float x = Reader::component(v, i, c);
              tm.colors[i][c] = std::isfinite(x) ? std::clamp(x, 0.f, 1.f) : 1.f;
            }
        }
        std::vector<std::uint32_t> idx;
        if (prim.indices >= 0) {
          idx = reader.readIndices(prim.indices);
        } else {
          idx.resize(nv);
          for (std::size_t i = 0; i < nv; ++i) idx[i] = std::uint32_t(i);
        }
        for (std::uint32_t i : idx)
          if (i >= nv) fail(file, who + ": index " + std::to_string(i) + " out of range (" + std::to_string(nv) + " vertices)");
        // Triangle lists as is; strips and fans unrolled with the spec's vertex order (§3.7.2.1).
        if (prim.mode == TINYGLTF_MODE_TRIANGLES) {
          if (idx.size() % 3 != 0) fail(file, who + ": index count is not a multiple of 3");
          tm.indices = std::move(idx);
        } else {
          for (std::size_t i = 0; i + 2 < idx.size(); ++i) {
            if (prim.mode == TINYGLTF_MODE_TRIANGLE_STRIP)
              tm.indices.insert(tm.indices.end(), {idx[i], idx[i + 1 + i % 2], idx[i + 2 - i % 2]});
            else
              tm.indices.insert(tm.indices.end(), {idx[i + 1], idx[i + 2], idx[0]});
          }
        }
        if (flip)
          for (std::size_t f = 0; f + 2 < tm.indices.size(); f += 3) std::swap(tm.indices[f + 1], tm.indices[f + 2]);
        if (prim.material >= int(model.materials.size())) fail(file, who + ": material does not exist");
        im.material = prim.material >= 0 ? prim.material : -1;
        out.meshes.push_back(std::move(im));
      }
    }
    placeCameraAndLight(model, node, world, file, out);
    for (int c : node.children) visit(c, world);
    onPath[std::size_t(ni)] = 0;
  };
  for (int r : roots) visit(r, DMat4(1.0));
  if (model.cameras.size() > out.cameras.size())
    out.warnings.push_back("/cameras: " + std::to_string(model.cameras.size() - out.cameras.size()) +
                           " camera(s) ignored (placed by no node of the default scene)");
  if (out.meshes.empty() && out.lights.empty() && out.cameras.empty())
    fail(file, "the default scene contains no triangle meshes, lights or cameras");
  return out;
}

ImportedScene importGltf(const std::filesystem::path& file) {
  const FolderResolver anywhere("/");
  ImportedScene scene = importGltf(anywhere, anywhere.nameOf(file));
  locateImageFiles(scene, anywhere.root());
  return scene;
}

}  // namespace lucent
