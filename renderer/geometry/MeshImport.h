#pragma once
// Mesh import: OBJ (tinyobjloader) and glTF 2.0 (tinygltf). Paths are already validated by the parser.
#include <filesystem>
#include <string>
#include <vector>

#include "renderer/core/Math.h"
#include "renderer/geometry/TriangleMesh.h"

namespace lucent {

// A material found in an imported file, mapped to ours by the parser (OBJ MTL Kd/Ks/Ns/Ke/Ni,
// glTF PBR metallic-roughness -> microfacet).
struct ImportedMaterial {
  std::string name;
  Color base_color{0.8f};
  std::filesystem::path base_color_texture;  // empty if none (absolute path)
  Color specular{0.f};
  float shininess = 0.f;
  float roughness = 1.f;
  float metallic = 0.f;
  float ior = 1.5f;
  Color emission{0.f};
  bool is_pbr = false;  // came from glTF metallic-roughness
};

struct ImportedMesh {
  TriangleMesh mesh;  // in the file's world space (node transforms applied)
  int material = -1;  // index into ImportedScene::materials, -1 = the shape's own material
};

struct ImportedScene {
  std::vector<ImportedMesh> meshes;
  std::vector<ImportedMaterial> materials;
  // Things that were imported only partly (skipped point/line primitives, embedded textures, ignored
  // extensions), one human-readable line each; empty for a file imported in full.
  std::vector<std::string> warnings;
};

ImportedScene importObj(const std::filesystem::path& file);   // throws Error with the loader's message
ImportedScene importGltf(const std::filesystem::path& file);  // .gltf or .glb

}  // namespace lucent
