#pragma once
// The validated, immutable scene: plain structs with their defaults in the struct (CONTRACT §2).
// Parsing and validation live in SceneParser; preparing for rendering (BVH, raster buffers) is per job.
#include <cstdint>
#include <filesystem>
#include <map>
#include <memory>
#include <optional>
#include <string>
#include <vector>

#include "renderer/core/Math.h"
#include "renderer/geometry/TriangleMesh.h"

namespace lucent {

struct FilmDesc {
  int width = 256;
  int height = 256;
};

enum class CameraType { Perspective, Orthographic };

struct CameraDesc {
  CameraType type = CameraType::Perspective;
  Vec3 position{0, 0, 0};
  Vec3 look_at{0, 0, -1};
  Vec3 up{0, 1, 0};
  float fov_y = 40.f;   // degrees, perspective
  float height = 2.f;   // world units, orthographic
  // Raster's clipping planes (view depth). Absent from the document, they are fitted to the scene's
  // bounds (fitDepthRange in geometry/Camera.h), so that any unit scale works; the ray tracers clip only
  // at planes the document gave (near_given / far_given), never at a default distance.
  float near = 0.01f;
  float far = 10000.f;
  bool near_given = false;
  bool far_given = false;
};

enum class RenderMode { Path, Whitted, Raster, Auto };
enum class ShadingFrequency { Flat, Gouraud, Phong };
enum class SamplerType { Sobol, Independent };      // extension: render.sampler
enum class LightStrategy { Mis, Bsdf, Light };      // extension: render.light_sampling
enum class PlanMode { Auto, Full };

struct RenderSettings {
  RenderMode mode = RenderMode::Path;
  int spp = 64;
  int max_depth = 8;
  std::uint64_t seed = 0;
  std::optional<double> seconds;       // time budget
  std::optional<double> target_error;  // stop when the relative error estimate reaches this
  int msaa = 1;                        // raster: 1, 4, 16
  ShadingFrequency shading = ShadingFrequency::Phong;
  // Extensions (documented in docs/scene-format.md).
  SamplerType sampler = SamplerType::Sobol;
  LightStrategy light_sampling = LightStrategy::Mis;
  int rr_depth = 3;                    // Russian roulette starts after this many bounces
  std::optional<float> clamp;          // explicit firefly clamp of sample radiance (off by default)
  bool cull_backfaces = false;         // raster
  int shadow_map_size = 1024;          // raster
  int threads = 0;                     // 0 = all cores (CLI --threads)
  PlanMode plan = PlanMode::Auto;      // CLI --plan
};

enum class TextureFilter { Nearest, Bilinear, Bicubic, Trilinear };
enum class TextureWrap { Repeat, Clamp, Mirror };  // glTF sampler wrapS / wrapT
// Which channels of an image file a texture reads: its colour (RGB), or its alpha channel replicated
// (alpha: 1 where the file has none, as glTF's base colour; alpha_or_grey: the grey value where the file
// has no alpha channel, as MTL map_d files are written). Alpha is linear, never sRGB-decoded.
enum class ImageChannels : std::uint8_t { Rgb, Alpha, AlphaOrGrey };

// A colour parameter: a constant, an image file or a procedural checker.
struct ColorDesc {
  enum class Kind { Constant, Image, Checker };
  Kind kind = Kind::Constant;
  Color value{0.8f, 0.8f, 0.8f};
  std::filesystem::path file;  // resolved: inside the scene's folder, or a stored blob (for `bytes`: a unique key)
  // The file's logical name (relative to the scene's root; "model.glb#image0" for embedded bytes): for
  // messages, and its extension tells the image format where the file's first bytes do not.
  std::string name;
  // Encoded image file bytes embedded in an imported model (GLB buffer view, data: URI); decoded by the
  // texture system like a file. Shared, so copies of the scene do not copy the image.
  std::shared_ptr<const std::string> bytes;
  float checker_scale = 8.f;
  Color checker_a{0.f};
  Color checker_b{1.f};
  TextureFilter filter = TextureFilter::Bilinear;
  // Imported textures (glTF, MTL options): the texel times `factor`; uv' = uv_transform * (u, v, 1)
  // before the lookup (KHR_texture_transform, MTL -o/-s); wrap modes per axis; `data` = a
  // non-colour image (no sRGB decoding).
  Color factor{1.f};
  glm::mat3 uv_transform{1.f};
  TextureWrap wrap_u = TextureWrap::Repeat, wrap_v = TextureWrap::Repeat;
  bool data = false;
  ImageChannels channels = ImageChannels::Rgb;
  bool isTexture() const { return kind != Kind::Constant; }
};

// How a material's coverage (alpha) is used (glTF alphaMode; MTL d / Tr / map_d).
enum class AlphaMode : std::uint8_t {
  Opaque,  // alpha ignored
  Mask,    // cut-out: the surface is absent where alpha < alpha_cutoff (every mode, shadows included)
  Blend,   // transparency: path/Whitted let a ray pass with probability 1 - alpha (stochastic), raster
           // keeps a pixel with probability alpha per pass (screen door): both converge to the blend
};

enum class MaterialType { Diffuse, Phong, Mirror, Dielectric, Microfacet };

struct MaterialDesc {
  std::string name;
  MaterialType type = MaterialType::Diffuse;
  ColorDesc albedo;              // diffuse, mirror, microfacet
  ColorDesc kd;                  // phong
  Color ks{0.f};                 // phong
  float shininess = 32.f;        // phong exponent
  float ior = 1.5f;              // dielectric; microfacet (KHR_materials_ior: its dielectric F0 and refraction)
  float roughness = 0.5f;        // microfacet (perceptual; alpha = roughness^2)
  float metallic = 0.f;          // microfacet
  // microfacet (glTF KHR_materials_specular, _transmission, _clearcoat; the scene's own microfacet):
  float specular = 1.f;          // scales the dielectric reflection's F0 and F90
  Color specular_color{1.f};     // tints the dielectric reflection's F0 (components >= 0)
  float transmission = 0.f;      // the dielectric's share that is rough glass (refracting, tinted by albedo)
  float clearcoat = 0.f;         // a clear coat (GGX, ior 1.5) layered on top
  float clearcoat_roughness = 0.f;
  // microfacet, from glTF: metallicRoughnessTexture (B = metallic, G = roughness, linear), multiplied
  // by `metallic` and `roughness`.
  ColorDesc metallic_roughness{ColorDesc::Kind::Constant, Color(1.f)};
  Color emission{0.f};           // radiance leaving the front side (CONTRACT §2)
  // Imported materials (glTF, MTL), not in the JSON schema:
  // emissiveTexture / map_Ke: multiplies `emission` per texel (the texture's factor stays 1).
  ColorDesc emission_texture{ColorDesc::Kind::Constant, Color(1.f)};
  // Tangent-space normal map (glTF normalTexture, MTL norm / map_Bump / bump): linear RGB, decoded as
  // n = 2 c - 1 with x, y scaled by normal_scale (glTF normalTexture.scale, MTL -bm).
  ColorDesc normal_map{ColorDesc::Kind::Constant, Color(0.5f, 0.5f, 1.f)};
  float normal_scale = 1.f;
  // Coverage: value.x (a constant; glTF baseColorFactor alpha, MTL d) or a texture's alpha channel
  // (times factor.x), used as alpha_mode says.
  AlphaMode alpha_mode = AlphaMode::Opaque;
  ColorDesc alpha{ColorDesc::Kind::Constant, Color(1.f)};
  float alpha_cutoff = 0.5f;
  // phong from MTL map_Ks: the texture replaces ks.
  ColorDesc ks_texture{ColorDesc::Kind::Constant, Color(0.f)};
  // Emission leaves both sides (extension of CONTRACT §2: "two_sided"); otherwise only the front: the
  // side of the counter-clockwise normal for meshes, outside for spheres.
  bool two_sided = false;
  bool isEmissive() const { return emission.x > 0 || emission.y > 0 || emission.z > 0; }
  // Any parameter varies over the surface (raster then shades per fragment from textures).
  bool isTextured() const {
    return (type == MaterialType::Phong ? kd.isTexture() || ks_texture.isTexture() : albedo.isTexture()) ||
           metallic_roughness.isTexture() || normal_map.isTexture() || emission_texture.isTexture();
  }
  bool hasNormalMap() const { return normal_map.isTexture(); }
  bool isAlphaTested() const { return alpha_mode != AlphaMode::Opaque; }
};

enum class ShapeType { Mesh, Sphere };

struct ShapeDesc {
  ShapeType type = ShapeType::Mesh;
  TriangleMesh mesh;       // world space (transform already applied), modifiers already run
  Vec3 center{0.f};        // sphere, world space
  float radius = 1.f;      // sphere, world space
  int material = 0;        // index into SceneDesc::materials
  std::string pointer;     // JSON pointer of the shape, for messages ("/shapes/3")
};

enum class LightType { Point, Directional, Environment, Spot };

struct LightDesc {
  LightType type = LightType::Point;
  Vec3 position{0.f};      // point, spot
  Color intensity{0.f};    // point, spot (on its axis), W/sr
  Vec3 direction{0, -1, 0};  // directional: the direction light travels; spot: its axis (normalized)
  // Spot (extension, KHR_lights_punctual's cone): full intensity within inner_angle of the axis, none
  // beyond outer_angle, and between them the extension's smooth falloff (spotFalloff in shading/Lights.h).
  // Radians, 0 <= inner_angle <= outer_angle <= pi/2.
  float inner_angle = 0.f;
  float outer_angle = 0.7853981634f;
  Color irradiance{0.f};   // directional
  Color radiance{0.f};     // environment
  bool shadows = true;
  float radius = 0.f;      // extension: light size for soft shadows (PCSS in raster)
};

// Something in the input that Lucent read only partly or ignored (an unsupported glTF extension or MTL
// statement, a skipped primitive), at the JSON pointer of the shape whose file it is in. Reported in the
// CLI's stderr, --stats and the job status; never silent.
struct SceneWarning {
  std::string pointer;
  std::string message;
};

struct SceneDesc {
  FilmDesc film;
  CameraDesc camera;
  RenderSettings render;
  std::vector<MaterialDesc> materials;
  std::vector<ShapeDesc> shapes;
  std::vector<LightDesc> lights;
  std::filesystem::path base_dir;  // where relative `file` paths resolved from
  // The document's "assets" manifest: logical file name -> SHA-256 (64 lowercase hex). Empty: the scene
  // names no blobs (its files, if any, resolved against base_dir).
  std::map<std::string, std::string> assets;
  std::vector<SceneWarning> warnings;

  std::size_t triangleCount() const {
    std::size_t n = 0;
    for (const auto& s : shapes) n += s.mesh.triangleCount();
    return n;
  }
};

}  // namespace lucent
