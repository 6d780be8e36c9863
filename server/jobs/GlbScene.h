#pragma once
// The scene of a one-request GLB job (POST /v1/jobs with Content-Type model/gltf-binary, issue 26):
// the GLB as the one shape of the scene, named "model.glb" in its "assets" manifest; the camera the
// file's default scene places first, else one that frames the model's bounds; the file's lights, else
// an environment plus a sun. JobService::submitGlb decides from a first parse which of these the scene
// gets; the document made is the job's scene (GET /v1/jobs/ID/scene), so the job is an ordinary one
// from then on.
#include <filesystem>
#include <optional>
#include <string>

#include "renderer/core/Math.h"

namespace lucent::server {

// The query of the request (validated by the HTTP layer); unset values are the defaults below or the
// scene format's own.
struct GlbJobSettings {
  int width = 640, height = 480;
  std::optional<int> spp;
  std::optional<double> seconds;
  std::optional<std::string> mode;
};

// The camera index the file's default scene places first (depth-first over its nodes, as the importer
// traverses them), nullopt when no node places one. Reads only the GLB's header and JSON chunk. Throws
// SceneError at "" when the bytes are not a binary glTF 2.0 file.
std::optional<int> glbFirstCamera(const std::filesystem::path& file);

struct GlbView {
  std::optional<int> gltf_camera;  // set: {"type": "gltf", "shape": 0, "camera": N}
  Vec3 position{0.f, 0.f, 1.f}, look_at{0.f};  // else a perspective camera from here
  float fov_y = 40.f;
  bool default_lights = false;                 // add the environment and the sun
};

// The framing camera for a model with these world bounds, seen by a film of this aspect (width/height):
// from the front (+Z, glTF's forward), a little to the right and above, at the distance where the
// bounding sphere fills the narrower field of view.
GlbView framingView(const Vec3& lo, const Vec3& hi, double aspect);

// The scene document (compact JSON).
std::string glbSceneJson(const std::string& digest, const GlbJobSettings& settings, const GlbView& view);

inline constexpr const char* kGlbAssetName = "model.glb";
inline constexpr const char* kGlbDefaultMaterial = "gltf_default";

}  // namespace lucent::server
