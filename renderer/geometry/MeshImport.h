#pragma once
// Mesh import: OBJ (tinyobjloader) and glTF 2.0 (tinygltf). A file and every file it references are
// found through an AssetResolver (the scene's folder or its manifest of stored blobs).
#include <cstddef>
#include <filesystem>
#include <memory>
#include <string>
#include <vector>

#include "renderer/core/Limits.h"
#include "renderer/core/Math.h"
#include "renderer/geometry/TriangleMesh.h"

namespace lucent {

// An image a material refers to: a file next to the model, or bytes embedded in the model (a GLB buffer
// view or a data: URI), which the texture system decodes from memory with the project's image library.
struct ImportedImage {
  // An image file: its logical name (AssetResolver), which the parser locates when a material that is
  // used has it. Embedded bytes: "<model's name>#image<N>", for messages.
  std::string name;
  // Embedded bytes: a unique key for the texture cache ("<model's path>#image<N>"). An image file: its
  // path, set by the parser when it locates it (and by the path-taking importers below).
  std::filesystem::path file;
  std::shared_ptr<const std::string> bytes;    // set for embedded images
  // Why the model's reference names no file (an absolute path, one leaving the scene's folder): an error
  // if a material that is used has this image.
  std::string invalid;
  bool empty() const { return name.empty() && file.empty() && invalid.empty(); }
  bool embedded() const { return bytes != nullptr; }
};

// A texture a material refers to: its image, the uv set, the sampler and the uv transform
// (KHR_texture_transform, MTL -o/-s), resolved by the importer.
struct ImportedTexture {
  enum class Wrap { Repeat, Clamp, Mirror };
  ImportedImage image;
  int texcoord = 0;                 // glTF TEXCOORD_n
  glm::mat3 uv_transform{1.f};      // uv' = M (u, v, 1)
  Wrap wrap_u = Wrap::Repeat, wrap_v = Wrap::Repeat;
  bool nearest = false;             // sampler magFilter NEAREST
  bool empty() const { return image.empty(); }
};

// A material found in an imported file, mapped to ours by the parser (OBJ MTL Kd/Ks/Ns/Ke/Ni,
// glTF PBR metallic-roughness -> microfacet).
struct ImportedMaterial {
  std::string name;
  Color base_color{0.8f};
  ImportedTexture base_color_texture;          // empty if none; multiplies base_color
  ImportedTexture metallic_roughness_texture;  // glTF: B = metallic, G = roughness; multiplies the factors
  int uv_set = 0;                              // the TEXCOORD_n the importer put in the mesh's uvs
  Color specular{0.f};
  float shininess = 0.f;
  float roughness = 1.f;
  float metallic = 0.f;
  float ior = 1.5f;                            // MTL Ni; glTF KHR_materials_ior
  // glTF KHR_materials_specular (specularFactor, specularColorFactor), _transmission
  // (transmissionFactor), _clearcoat (clearcoatFactor, clearcoatRoughnessFactor).
  float specular_factor = 1.f;
  Color specular_color{1.f};
  float transmission = 0.f;
  float clearcoat = 0.f;
  float clearcoat_roughness = 0.f;
  Color emission{0.f};
  ImportedTexture emission_texture;            // glTF emissiveTexture, MTL map_Ke: multiplies emission
  ImportedTexture normal_texture;              // glTF normalTexture, MTL norm / map_Bump / bump
  float normal_scale = 1.f;                    // glTF normalTexture.scale, MTL -bm
  ImportedTexture specular_texture;            // MTL map_Ks
  // Coverage: glTF alphaMode (base colour alpha x baseColorFactor alpha), MTL d / Tr / map_d.
  enum class Alpha { Opaque, Mask, Blend } alpha_mode = Alpha::Opaque;
  float alpha = 1.f;
  float alpha_cutoff = 0.5f;
  ImportedTexture alpha_texture;               // its alpha channel (or, alpha_from_grey, its grey value)
  bool alpha_from_grey = false;
  bool is_pbr = false;  // glTF metallic-roughness, or an MTL with the PBR extension's Pr / Pm
  // MTL illum models that are not Phong: 3 and 5 (ray-traced reflection) -> mirror of Ks; 4, 6, 7
  // (refraction, glass) -> dielectric of Ni.
  enum class Special { None, Mirror, Glass } special = Special::None;
};

struct ImportedMesh {
  TriangleMesh mesh;  // in the file's world space (node transforms applied)
  int material = -1;  // index into ImportedScene::materials, -1 = the shape's own material
};

// A KHR_lights_punctual light placed by a node: in the file's world space (node transforms applied; the
// light shines down its node's -Z), in the extension's units (`intensity` = colour x intensity: candela
// for point and spot, lux for directional). The parser converts it to a scene light.
struct ImportedLight {
  enum class Type { Point, Spot, Directional } type = Type::Point;
  glm::dvec3 position{0.0};
  glm::dvec3 direction{0.0, 0.0, -1.0};  // unit; the direction the light travels (spot: its axis)
  Color intensity{1.f};
  double inner_cone = 0.0, outer_cone = 0.7853981634;  // radians (spot)
  double range = 0.0;                                  // 0: absent (infinite)
  std::string who;  // "/extensions/KHR_lights_punctual/lights/<i> (\"name\")", for messages
};

// A camera placed by a node (the first node of the traversal that uses it), in the file's world space:
// the node's origin, its -Z (view) and +Y (up) axes, and the length its transform gives a unit along -Z
// (the node's scale, which scales the projection's distances).
struct ImportedCamera {
  int index = -1;  // into the file's cameras
  bool orthographic = false;
  double yfov = 0.0, aspect = 0.0;  // perspective: radians; aspect 0 = absent
  double xmag = 0.0, ymag = 0.0;    // orthographic: half-width / half-height
  double znear = 0.0, zfar = 0.0;   // zfar 0 = absent (infinite perspective)
  glm::dvec3 position{0.0}, forward{0.0, 0.0, -1.0}, up{0.0, 1.0, 0.0};
  double scale = 1.0;
  std::string who;  // "/cameras/<i> (\"name\")"
};

struct ImportedScene {
  std::vector<ImportedMesh> meshes;
  std::vector<ImportedMaterial> materials;
  std::vector<ImportedLight> lights;    // glTF KHR_lights_punctual, one per node that places a light
  std::vector<ImportedCamera> cameras;  // glTF cameras placed by a node, by camera index (first node wins)
  // Things that were imported only partly (skipped point/line primitives, embedded textures, ignored
  // extensions), one human-readable line each; empty for a file imported in full.
  std::vector<std::string> warnings;
};

class AssetResolver;

// The file with logical name `name`, and the files it references, read through `files`. Throws Error
// with the loader's message, or SceneError("", ...) when a reference cannot be resolved (Kind::TooLarge
// over a size limit).
ImportedScene importObj(const AssetResolver& files, const std::string& name);
// glTF text or GLB (told apart by the file's first bytes, not its name). Inside the file only data: URIs
// (each at most `max_data_uri_bytes`) and relative names resolve; other schemes, absolute paths and names
// leaving the scene's folder are errors.
ImportedScene importGltf(const AssetResolver& files, const std::string& name,
                         std::size_t max_data_uri_bytes = limits::kMaxDataUriBytes);

// A file given by its path, its references resolved anywhere on the file system (trusted callers: tests
// and tools); image files come back with `file` set.
ImportedScene importObj(const std::filesystem::path& file);
ImportedScene importGltf(const std::filesystem::path& file);
// Sets `file` = root / name of every image file the scene's materials name (the path-taking importers).
void locateImageFiles(ImportedScene& scene, const std::filesystem::path& root);

}  // namespace lucent
