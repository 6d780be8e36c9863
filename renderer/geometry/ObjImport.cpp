// Wavefront OBJ + MTL import through tinyobjloader. Each (OBJ shape, material) pair becomes one
// ImportedMesh, with vertices de-duplicated on their (position, normal, texcoord) index triple.
// The loader itself does not bound-check face indices nor confine `mtllib` paths, so both are done here:
// the material libraries and textures an OBJ names are found through the scene's AssetResolver only.
#include <tiny_obj_loader.h>

#include <algorithm>
#include <cstdint>
#include <fstream>
#include <map>
#include <set>
#include <sstream>
#include <system_error>
#include <unordered_map>

#include "renderer/core/Error.h"
#include "renderer/core/Limits.h"
#include "renderer/geometry/AssetResolver.h"
#include "renderer/geometry/MeshImport.h"

namespace lucent {
namespace {

namespace fs = std::filesystem;

std::string readBounded(const fs::path& file, const std::string& shown, const char* what) {
  std::error_code ec;
  const auto size = fs::file_size(file, ec);
  if (ec) throw Error(std::string("cannot read ") + what + " '" + shown + "': " + ec.message());
  if (size > limits::kMaxAssetBytes)
    throw SceneError("", std::string(what) + " '" + shown + "' is larger than " + std::to_string(limits::kMaxAssetBytes) +
                             " bytes", SceneError::Kind::TooLarge);
  std::ifstream in(file, std::ios::binary);
  if (!in) throw Error(std::string("cannot open ") + what + " '" + shown + "'");
  std::string data(static_cast<std::size_t>(size), '\0');
  in.read(data.data(), static_cast<std::streamsize>(size));
  if (static_cast<std::uintmax_t>(in.gcount()) != size)
    throw Error(std::string("short read of ") + what + " '" + shown + "'");
  return data;
}

// Resolves `mtllib` names through the scene's resolver: an OBJ handed to a server must not be able to
// make it read /etc/passwd as a material library, nor any file the scene does not name.
class ConfinedMaterialReader : public tinyobj::MaterialReader {
 public:
  ConfinedMaterialReader(const AssetResolver& files, std::string obj) : files_(files), obj_(std::move(obj)) {}

  bool operator()(const std::string& lib, std::vector<tinyobj::material_t>* materials,
                  std::map<std::string, int>* matMap, std::string* warn, std::string* err) override {
    // Not thrown through tinyobjloader's frames: recorded and rethrown by importObj.
    std::string data;
    try {
      const std::string name = assetName(obj_, lib);
      data = readBounded(files_.locate(name), name, "material library");
    } catch (const SceneError& e) {
      fail("mtllib '" + lib + "': " + e.what(), e.kind());
      return false;
    } catch (const Error& e) {
      fail("mtllib '" + lib + "': " + e.what(), SceneError::Kind::Invalid);
      return false;
    }
    scanStatements(lib, data);
    std::istringstream in(data);
    tinyobj::LoadMtl(matMap, materials, &in, warn, err);
    return true;
  }

  // Statements seen per material name, and the warnings for the ones Lucent does not honour.
  const std::map<std::string, std::set<std::string>>& statements() const { return statements_; }
  const std::vector<std::string>& ignored() const { return ignored_; }

  const std::string& failure() const { return failure_; }
  SceneError::Kind failureKind() const { return failureKind_; }

 private:
  void fail(std::string message, SceneError::Kind kind) {
    if (!failure_.empty()) return;
    failure_ = std::move(message);
    failureKind_ = kind;
  }
  // Every statement of the MTL, so that nothing is dropped without a word (tinyobjloader parses many
  // that Lucent has no use for, and keeps unknown ones silently).
  void scanStatements(const std::string& lib, const std::string& data) {
    static const std::map<std::string, const char*> kIgnored = {
        {"Ka", "ambient colour: light comes from the scene's lights"},
        {"map_Ka", "ambient texture: light comes from the scene's lights"},
        {"Tf", "transmission filter colour"},
        {"map_Ns", "shininess texture: the constant Ns is used"},
        {"disp", "displacement map"},
        {"decal", "decal texture"},
        {"refl", "reflection map: reflections are traced"},
        {"sharpness", "reflection sharpness"},
        {"map_Pr", "roughness texture: the constant Pr is used"},
        {"map_Pm", "metallic texture: the constant Pm is used"},
        {"Ps", "sheen"}, {"map_Ps", "sheen texture"}, {"Pc", "clearcoat"}, {"Pcr", "clearcoat roughness"},
        {"aniso", "anisotropy"}, {"anisor", "anisotropy rotation"}};
    static const std::set<std::string> kRead = {"newmtl", "Kd",  "Ks",    "Ns",       "Ke",       "Ni",
                                                "illum",  "map_Kd", "Pr", "Pm",     "d",        "Tr",
                                                "map_d",  "map_Ks", "map_Ke", "map_Bump", "map_bump", "bump",
                                                "norm"};
    std::istringstream in(data);
    std::string current, line;
    std::set<std::pair<std::string, std::string>> said;
    while (std::getline(in, line)) {
      std::istringstream ls(line);
      std::string key;
      if (!(ls >> key) || key[0] == '#') continue;
      if (key == "newmtl") {
        ls >> current;
        statements_[current];
        continue;
      }
      statements_[current].insert(key);
      if (kRead.count(key)) continue;
      if (!said.insert({current, key}).second) continue;
      auto it = kIgnored.find(key);
      ignored_.push_back(lib + ": material '" + current + "': '" + key + "' ignored (" +
                         (it != kIgnored.end() ? it->second : "not an MTL statement Lucent knows") + ")");
    }
  }

  const AssetResolver& files_;
  std::string obj_;
  std::string failure_;
  SceneError::Kind failureKind_ = SceneError::Kind::Invalid;
  std::map<std::string, std::set<std::string>> statements_;
  std::vector<std::string> ignored_;
};

struct IndexKey {
  int v, n, t;
  bool operator==(const IndexKey& o) const { return v == o.v && n == o.n && t == o.t; }
};
struct IndexKeyHash {
  std::size_t operator()(const IndexKey& k) const {
    std::uint64_t h = static_cast<std::uint32_t>(k.v);
    h = h * 0x9E3779B97F4A7C15ull ^ static_cast<std::uint32_t>(k.n);
    h = h * 0x9E3779B97F4A7C15ull ^ static_cast<std::uint32_t>(k.t);
    return static_cast<std::size_t>(h ^ (h >> 29));
  }
};

// The image an MTL file names, relative to the OBJ's folder. Many exporters run on Windows and write
// `.\\tex.jpg` or `maps\\tex.png`: a backslash is taken as a separator unless a file of that literal
// name exists. A name that cannot be a file of the scene is kept as `invalid`: an error only if a
// material that is used has it, as a missing file is.
ImportedImage textureImage(const AssetResolver& files, const std::string& obj, const std::string& ref) {
  ImportedImage image;
  try {
    if (ref.find('\\') != std::string::npos) {
      try {
        std::string literal = assetName(obj, ref);
        if (files.exists(literal)) image.name = std::move(literal);
      } catch (const SceneError&) {
      }
    }
    if (image.name.empty()) {
      std::string s = ref;
      std::replace(s.begin(), s.end(), '\\', '/');
      image.name = assetName(obj, s);
    }
  } catch (const SceneError& e) {
    image.name.clear();
    image.invalid = "texture '" + ref + "': " + e.what();
  }
  return image;
}

ImportedMaterial convertMaterial(const tinyobj::material_t& m, const AssetResolver& files, const std::string& obj,
                                 const std::set<std::string>& statements) {
  ImportedMaterial out;
  out.name = m.name;
  out.base_color = Color(m.diffuse[0], m.diffuse[1], m.diffuse[2]);
  out.specular = Color(m.specular[0], m.specular[1], m.specular[2]);
  out.shininess = m.shininess;
  out.ior = m.ior;
  out.emission = Color(m.emission[0], m.emission[1], m.emission[2]);
  out.roughness = m.roughness;
  out.metallic = m.metallic;
  // The PBR extension of MTL (Pr roughness, Pm metallic): the glTF-style microfacet material.
  out.is_pbr = statements.count("Pr") || statements.count("Pm");
  if (!statements.count("Pr")) out.roughness = 1.f;
  switch (m.illum) {
    case 3:
    case 5: out.special = ImportedMaterial::Special::Mirror; break;
    case 4:
    case 6:
    case 7: out.special = ImportedMaterial::Special::Glass; break;
    default: break;
  }
  if (out.special == ImportedMaterial::Special::Glass && !(out.ior > 0.f)) out.ior = 1.5f;
  // Texture names are relative to the OBJ's folder.
  auto texture = [&](const std::string& name, const tinyobj::texture_option_t& opt) {
    ImportedTexture t;
    if (name.empty()) return t;
    t.image = textureImage(files, obj, name);
    // -o u v w (origin offset) and -s u v w (scale): uv' = o + s uv in OBJ's v-up space. Lucent's v is
    // flipped (v_l = 1 - v), so in our space uv' = (o_u + s_u u, 1 - o_v - s_v + s_v v).
    const float su = opt.scale[0], sv = opt.scale[1], ou = opt.origin_offset[0], ov = opt.origin_offset[1];
    if (su != 1.f || sv != 1.f || ou != 0.f || ov != 0.f) {
      glm::mat3 m(1.f);
      m[0][0] = su;
      m[1][1] = sv;
      m[2][0] = ou;
      m[2][1] = 1.f - ov - sv;
      t.uv_transform = m;
    }
    if (opt.clamp) t.wrap_u = t.wrap_v = ImportedTexture::Wrap::Clamp;
    return t;
  };
  out.base_color_texture = texture(m.diffuse_texname, m.diffuse_texopt);
  // map_Ks: a specular colour per texel (phong, when Ns > 0).
  out.specular_texture = texture(m.specular_texname, m.specular_texopt);
  // map_Ke multiplies Ke; exporters that write map_Ke with Ke 0 mean the texture alone.
  out.emission_texture = texture(m.emissive_texname, m.emissive_texopt);
  if (!out.emission_texture.empty() && !(maxComponent(out.emission) > 0.f)) out.emission = Color(1.f);
  // norm (a tangent-space normal map), else map_Bump / bump: exporters (Blender's among them) write
  // normal maps there, so an RGB image there is read as a normal map with -bm as its scale; a grey one
  // is a height map, which is not read (dropped when the texture loads, docs/scene-format.md).
  if (!m.normal_texname.empty()) {
    out.normal_texture = texture(m.normal_texname, m.normal_texopt);
    out.normal_scale = m.normal_texopt.bump_multiplier;
  } else if (!m.bump_texname.empty()) {
    out.normal_texture = texture(m.bump_texname, m.bump_texopt);
    out.normal_scale = m.bump_texopt.bump_multiplier;
  }
  // Coverage: d (or 1 - Tr, as tinyobjloader reads it). map_d is a cut-out (alpha test at 0.5 of
  // d x the map's alpha, or its grey value); a constant d < 1 alone is a uniform transparency (blend).
  out.alpha = std::clamp(float(m.dissolve), 0.f, 1.f);
  if (!m.alpha_texname.empty()) {
    out.alpha_mode = ImportedMaterial::Alpha::Mask;
    out.alpha_texture = texture(m.alpha_texname, m.alpha_texopt);
    out.alpha_from_grey = true;
  } else if (out.alpha < 1.f) {
    out.alpha_mode = ImportedMaterial::Alpha::Blend;
  }
  return out;
}

}  // namespace

ImportedScene importObj(const AssetResolver& files, const std::string& name) {
  std::istringstream in(readBounded(files.locate(name), name, "OBJ file"));
  ConfinedMaterialReader reader(files, name);

  tinyobj::attrib_t attrib;
  std::vector<tinyobj::shape_t> shapes;
  std::vector<tinyobj::material_t> materials;
  std::string warn, err;
  const bool ok = tinyobj::LoadObj(&attrib, &shapes, &materials, &warn, &err, &in, &reader, /*triangulate=*/true,
                                   /*default_vcols_fallback=*/false);
  if (!reader.failure().empty()) throw SceneError("", name + ": " + reader.failure(), reader.failureKind());
  if (!ok) throw Error(name + ": " + (err.empty() ? std::string("cannot parse OBJ") : err));

  const int numV = static_cast<int>(attrib.vertices.size() / 3);
  const int numN = static_cast<int>(attrib.normals.size() / 3);
  const int numT = static_cast<int>(attrib.texcoords.size() / 2);

  ImportedScene scene;
  // tinyobjloader reports recoverable problems (e.g. an unsupported statement) one per line.
  std::istringstream warnings(warn);
  for (std::string line; std::getline(warnings, line);)
    if (!line.empty()) scene.warnings.push_back(line);
  for (const std::string& w : reader.ignored()) scene.warnings.push_back(w);
  static const std::set<std::string> kNone;
  for (const auto& m : materials) {
    auto it = reader.statements().find(m.name);
    scene.materials.push_back(convertMaterial(m, files, name, it != reader.statements().end() ? it->second : kNone));
  }

  for (const auto& shape : shapes) {
    const auto& mesh = shape.mesh;
    // Faces are triangles after triangulation; fan-triangulated polygons keep num_face_vertices == 3.
    std::size_t offset = 0;
    // Group faces by material, keeping the order of first appearance.
    std::vector<int> order;
    std::unordered_map<int, std::vector<std::size_t>> facesByMaterial;  // material -> face offsets
    for (std::size_t f = 0; f < mesh.num_face_vertices.size(); ++f) {
      const unsigned nv = mesh.num_face_vertices[f];
      if (nv != 3) throw Error(name + ": face with " + std::to_string(nv) + " vertices");
      int mat = f < mesh.material_ids.size() ? mesh.material_ids[f] : -1;
      if (mat < -1 || mat >= static_cast<int>(materials.size())) mat = -1;
      auto [it, inserted] = facesByMaterial.try_emplace(mat);
      if (inserted) order.push_back(mat);
      it->second.push_back(offset);
      offset += nv;
    }
    if (offset > mesh.indices.size()) throw Error(name + ": truncated face list");

    for (int mat : order) {
      const auto& faces = facesByMaterial[mat];
      bool allNormals = true, allUvs = true;
      for (std::size_t f : faces)
        for (std::size_t k = 0; k < 3; ++k) {
          const tinyobj::index_t idx = mesh.indices[f + k];
          if (idx.vertex_index < 0 || idx.vertex_index >= numV)
            throw Error(name + ": face references vertex " + std::to_string(idx.vertex_index + 1) +
                        " but the file has " + std::to_string(numV));
          if (idx.normal_index >= numN || idx.texcoord_index >= numT)
            throw Error(name + ": face references a missing normal or texture coordinate");
          allNormals = allNormals && idx.normal_index >= 0;
          allUvs = allUvs && idx.texcoord_index >= 0;
        }

      ImportedMesh out;
      out.material = mat;
      std::unordered_map<IndexKey, std::uint32_t, IndexKeyHash> remap;
      out.mesh.indices.reserve(faces.size() * 3);
      for (std::size_t f : faces)
        for (std::size_t k = 0; k < 3; ++k) {
          const tinyobj::index_t idx = mesh.indices[f + k];
          const IndexKey key{idx.vertex_index, allNormals ? idx.normal_index : -1, allUvs ? idx.texcoord_index : -1};
          auto [it, inserted] = remap.try_emplace(key, static_cast<std::uint32_t>(out.mesh.positions.size()));
          if (inserted) {
            const auto v = static_cast<std::size_t>(key.v) * 3;
            out.mesh.positions.emplace_back(attrib.vertices[v], attrib.vertices[v + 1], attrib.vertices[v + 2]);
            if (allNormals) {
              const auto n = static_cast<std::size_t>(key.n) * 3;
              out.mesh.normals.emplace_back(attrib.normals[n], attrib.normals[n + 1], attrib.normals[n + 2]);
            }
            if (allUvs) {
              // OBJ puts v = 0 at the bottom of the image; Lucent's uv (0,0) is the top-left texel.
              const auto t = static_cast<std::size_t>(key.t) * 2;
              out.mesh.uvs.emplace_back(attrib.texcoords[t], 1.f - attrib.texcoords[t + 1]);
            }
          }
          out.mesh.indices.push_back(it->second);
        }
      scene.meshes.push_back(std::move(out));
    }
  }
  return scene;
}

void locateImageFiles(ImportedScene& scene, const std::filesystem::path& root) {
  for (ImportedMaterial& m : scene.materials)
    for (ImportedTexture* t : {&m.base_color_texture, &m.metallic_roughness_texture, &m.emission_texture,
                               &m.normal_texture, &m.specular_texture, &m.alpha_texture})
      if (!t->image.embedded() && !t->image.name.empty()) t->image.file = (root / t->image.name).lexically_normal();
}

ImportedScene importObj(const std::filesystem::path& file) {
  const FolderResolver anywhere("/");
  ImportedScene scene = importObj(anywhere, anywhere.nameOf(file));
  locateImageFiles(scene, anywhere.root());
  return scene;
}

}  // namespace lucent
