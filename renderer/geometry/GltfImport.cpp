// glTF 2.0 import (.gltf and .glb) through tinygltf: the meshes of the default scene with their node
// transforms applied, and PBR metallic-roughness materials.
//
// Debian's libtinygltf ships the parser compiled, so this file only includes the declarations. Images
// are never decoded here: the texture system loads base-colour textures by path, so a no-op image
// callback keeps import fast and independent of image formats.
#include <tiny_gltf.h>

#include <array>
#include <cstring>
#include <functional>
#include <string>

#include "renderer/core/Error.h"
#include "renderer/core/Limits.h"
#include "renderer/geometry/MeshImport.h"

namespace lucent {

namespace {

using DMat4 = glm::dmat4;

[[noreturn]] void fail(const std::filesystem::path& file, const std::string& what) {
  throw Error("glTF " + file.string() + ": " + what);
}

bool skipImageDecoding(tinygltf::Image*, const int, std::string*, std::string*, int, int, const unsigned char*, int,
                       void*) {
  return true;
}

// RFC 3986 percent-decoding of a relative URI (glTF stores URIs encoded, e.g. "my%20file.png").
std::string decodeUri(const std::string& s) {
  std::string out;
  out.reserve(s.size());
  auto hex = [](char c) -> int {
    if (c >= '0' && c <= '9') return c - '0';
    if (c >= 'a' && c <= 'f') return c - 'a' + 10;
    if (c >= 'A' && c <= 'F') return c - 'A' + 10;
    return -1;
  };
  for (std::size_t i = 0; i < s.size(); ++i) {
    if (s[i] == '%' && i + 2 < s.size() && hex(s[i + 1]) >= 0 && hex(s[i + 2]) >= 0) {
      out.push_back(char(hex(s[i + 1]) * 16 + hex(s[i + 2])));
      i += 2;
    } else {
      out.push_back(s[i]);
    }
  }
  return out;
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

ImportedMaterial convertMaterial(const tinygltf::Model& model, const tinygltf::Material& src, std::size_t index,
                                 const std::filesystem::path& file, std::vector<std::string>& warnings) {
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
  if (auto it = src.extensions.find("KHR_materials_ior"); it != src.extensions.end()) {
    if (it->second.Has("ior") && it->second.Get("ior").IsNumber()) m.ior = float(it->second.Get("ior").GetNumberAsDouble());
  }
  const std::string who = "material \"" + m.name + "\"";
  if (pbr.metallicRoughnessTexture.index >= 0) warnings.push_back(who + ": metallicRoughnessTexture ignored (factors used)");
  if (src.normalTexture.index >= 0) warnings.push_back(who + ": normalTexture ignored");
  if (src.emissiveTexture.index >= 0) warnings.push_back(who + ": emissiveTexture ignored (factor used)");
  const int ti = pbr.baseColorTexture.index;
  if (ti >= 0) {
    if (std::size_t(ti) >= model.textures.size()) fail(file, who + ": baseColorTexture " + std::to_string(ti) + " does not exist");
    const int si = model.textures[std::size_t(ti)].source;
    if (si < 0 || std::size_t(si) >= model.images.size()) {
      warnings.push_back(who + ": base colour texture has no image source; ignored");
    } else {
      const tinygltf::Image& img = model.images[std::size_t(si)];
      if (img.uri.empty() || img.uri.rfind("data:", 0) == 0) {
        warnings.push_back(who + ": base colour image is embedded in the file (not supported); texture ignored");
      } else {
        m.base_color_texture =
            std::filesystem::absolute(file.parent_path() / std::filesystem::path(decodeUri(img.uri))).lexically_normal();
        if (pbr.baseColorTexture.texCoord != 0)
          warnings.push_back(who + ": base colour texture uses TEXCOORD_" + std::to_string(pbr.baseColorTexture.texCoord) +
                             "; TEXCOORD_0 is used");
      }
    }
  }
  return m;
}

}  // namespace

ImportedScene importGltf(const std::filesystem::path& file) {
  tinygltf::TinyGLTF loader;
  loader.SetImageLoader(&skipImageDecoding, nullptr);
  tinygltf::Model model;
  std::string err, warn;
  std::string ext = file.extension().string();
  std::transform(ext.begin(), ext.end(), ext.begin(), [](unsigned char c) { return char(std::tolower(c)); });
  const bool binary = ext == ".glb";
  if (!binary && ext != ".gltf") fail(file, "extension must be .gltf or .glb");
  const bool ok = binary ? loader.LoadBinaryFromFile(&model, &err, &warn, file.string())
                         : loader.LoadASCIIFromFile(&model, &err, &warn, file.string());
  auto trim = [](std::string s) {
    while (!s.empty() && (s.back() == '\n' || s.back() == '\r' || s.back() == ' ')) s.pop_back();
    return s;
  };
  if (!ok) fail(file, trim(err.empty() ? warn : err));

  ImportedScene out;
  if (!warn.empty()) out.warnings.push_back("tinygltf: " + trim(warn));
  static const char* kSupported[] = {"KHR_mesh_quantization", "KHR_materials_emissive_strength", "KHR_materials_ior"};
  for (const std::string& e : model.extensionsRequired) {
    if (std::find(std::begin(kSupported), std::end(kSupported), e) == std::end(kSupported))
      fail(file, "requires unsupported extension " + e);
  }

  for (std::size_t i = 0; i < model.materials.size(); ++i)
    out.materials.push_back(convertMaterial(model, model.materials[i], i, file, out.warnings));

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
        if (auto it = prim.attributes.find("TEXCOORD_0"); it != prim.attributes.end()) {
          tm.uvs = reader.readVec<2>(it->second, "TEXCOORD_0");  // glTF's uv origin is the image's top-left, like ours
          if (tm.uvs.size() != nv) fail(file, who + ": TEXCOORD_0 count differs from POSITION count");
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
    for (int c : node.children) visit(c, world);
    onPath[std::size_t(ni)] = 0;
  };
  for (int r : roots) visit(r, DMat4(1.0));
  if (out.meshes.empty()) fail(file, "the default scene contains no triangle meshes");
  return out;
}

}  // namespace lucent
