#include "server/jobs/GlbScene.h"

#include <cmath>
#include <cstdint>
#include <cstring>
#include <fstream>
#include <nlohmann/json.hpp>

#include "renderer/core/Error.h"

namespace lucent::server {
using nlohmann::json;

namespace {

std::uint32_t le32(const unsigned char* p) {
  return std::uint32_t(p[0]) | std::uint32_t(p[1]) << 8 | std::uint32_t(p[2]) << 16 | std::uint32_t(p[3]) << 24;
}

[[noreturn]] void notGlb(const std::string& why) {
  throw SceneError("", "the body is not a binary glTF 2.0 file (GLB): " + why);
}

// Depth-first over the node and its children (cycles and bad indices end the walk: the importer
// reports those).
std::optional<int> firstCamera(const json& nodes, const json& index, int depth) {
  if (depth > 64 || !index.is_number_unsigned() || index.get<std::size_t>() >= nodes.size()) return std::nullopt;
  const json& node = nodes[index.get<std::size_t>()];
  if (!node.is_object()) return std::nullopt;
  if (node.contains("camera") && node["camera"].is_number_unsigned()) return node["camera"].get<int>();
  if (node.contains("children") && node["children"].is_array())
    for (const json& c : node["children"])
      if (auto cam = firstCamera(nodes, c, depth + 1)) return cam;
  return std::nullopt;
}

json vec(const Vec3& v) { return json::array({v.x, v.y, v.z}); }

}  // namespace

std::optional<int> glbFirstCamera(const std::filesystem::path& file) {
  std::ifstream in(file, std::ios::binary);
  unsigned char head[20];
  if (!in.read(reinterpret_cast<char*>(head), sizeof head)) notGlb("shorter than a GLB header (20 bytes)");
  if (std::memcmp(head, "glTF", 4) != 0) notGlb("it does not start with the magic 'glTF'");
  if (le32(head + 4) != 2) notGlb("version " + std::to_string(le32(head + 4)) + ", not 2");
  const std::uint32_t total = le32(head + 8), jsonLength = le32(head + 12);
  if (std::memcmp(head + 16, "JSON", 4) != 0) notGlb("its first chunk is not the JSON chunk");
  std::error_code ec;
  const auto size = std::filesystem::file_size(file, ec);
  if (ec || total != size) notGlb("its header says " + std::to_string(total) + " bytes, the body has " + std::to_string(size));
  if (std::uint64_t(jsonLength) + 20 > size) notGlb("its JSON chunk runs past the end of the body");
  std::string text(jsonLength, '\0');
  if (!in.read(text.data(), jsonLength)) notGlb("its JSON chunk cannot be read");
  const json doc = json::parse(text, nullptr, /*allow_exceptions=*/false);
  if (!doc.is_object()) notGlb("its JSON chunk is not a JSON object");
  if (!doc.contains("nodes") || !doc["nodes"].is_array()) return std::nullopt;
  const json& nodes = doc["nodes"];
  // The default scene ("scene", else the first one), its root nodes in order.
  if (!doc.contains("scenes") || !doc["scenes"].is_array() || doc["scenes"].empty()) return std::nullopt;
  std::size_t si = 0;
  if (doc.contains("scene") && doc["scene"].is_number_unsigned()) si = doc["scene"].get<std::size_t>();
  if (si >= doc["scenes"].size() || !doc["scenes"][si].is_object()) return std::nullopt;
  const json& scene = doc["scenes"][si];
  if (!scene.contains("nodes") || !scene["nodes"].is_array()) return std::nullopt;
  for (const json& n : scene["nodes"])
    if (auto cam = firstCamera(nodes, n, 0)) return cam;
  return std::nullopt;
}

GlbView framingView(const Vec3& lo, const Vec3& hi, double aspect) {
  GlbView v;
  const glm::dvec3 a(lo), b(hi);
  const glm::dvec3 center = 0.5 * (a + b);
  double radius = 0.5 * glm::length(b - a);
  if (!(radius > 0.0) || !std::isfinite(radius)) radius = 1.0;  // a flat point: any distance shows it
  const double halfV = glm::radians(double(v.fov_y)) / 2.0;
  const double halfH = std::atan(std::tan(halfV) * aspect);
  const double distance = 1.05 * radius / std::sin(std::min(halfV, halfH));
  const glm::dvec3 from = glm::normalize(glm::dvec3(0.55, 0.4, 1.0));
  v.position = Vec3(center + distance * from);
  v.look_at = Vec3(center);
  return v;
}

std::string glbSceneJson(const std::string& digest, const GlbJobSettings& s, const GlbView& view) {
  json scene;
  scene["assets"] = {{kGlbAssetName, "sha256:" + digest}};
  scene["film"] = {{"width", s.width}, {"height", s.height}};
  if (view.gltf_camera)
    scene["camera"] = {{"type", "gltf"}, {"shape", 0}, {"camera", *view.gltf_camera}};
  else
    scene["camera"] = {{"type", "perspective"}, {"position", vec(view.position)}, {"look_at", vec(view.look_at)},
                       {"up", json::array({0, 1, 0})}, {"fov_y", view.fov_y}};
  // glTF 2.0 §3.9.6: a primitive without a material gets the material of all defaults (base colour 1,
  // metallic 1, roughness 1); the shape's fallback material is that one.
  scene["materials"] = {{kGlbDefaultMaterial, {{"type", "microfacet"}, {"albedo", json::array({1, 1, 1})},
                                               {"roughness", 1}, {"metallic", 1}}}};
  scene["shapes"] = json::array({{{"type", "gltf"}, {"file", kGlbAssetName}, {"material", kGlbDefaultMaterial}}});
  json lights = json::array();
  if (view.default_lights) {
    // A sky of radiance 0.25 and a sun of 2.5 W/m^2 from the upper right front: a white diffuse surface
    // facing the sun comes out near 1.
    lights.push_back({{"type", "environment"}, {"radiance", json::array({0.25, 0.25, 0.25})}});
    const glm::dvec3 travel = -glm::normalize(glm::dvec3(0.4, 1.0, 0.6));
    lights.push_back({{"type", "directional"}, {"direction", json::array({travel.x, travel.y, travel.z})},
                      {"irradiance", json::array({2.5, 2.5, 2.5})}});
  }
  scene["lights"] = std::move(lights);
  json render = json::object();
  if (s.spp) render["spp"] = *s.spp;
  if (s.seconds) render["seconds"] = *s.seconds;
  if (s.mode) render["mode"] = *s.mode;
  if (!render.empty()) scene["render"] = std::move(render);
  return scene.dump();
}

}  // namespace lucent::server
