// The scene parser's film, camera and render sections, and the render settings written back as JSON.
#include "renderer/scene/Parser.h"

namespace lucent::parse {

void Parser::parseFilm(const json& j, const std::string& ptr) {
  Obj o(j, ptr, "film");
  o.allow({"width", "height"});
  desc_.film.width = dimension(o, "width", desc_.film.width);
  desc_.film.height = dimension(o, "height", desc_.film.height);
  const std::int64_t pixels = std::int64_t(desc_.film.width) * desc_.film.height;
  if (pixels > lim_.max_pixels)
    fail(ptr, "film has " + std::to_string(pixels) + " pixels; the limit is " + std::to_string(lim_.max_pixels),
         Kind::TooLarge);
}

int Parser::dimension(const Obj& o, std::string_view key, int def) {
  const std::int64_t v = o.getInteger(key, def);
  if (v < 1) fail(o.ptr(key), std::string(key) + " must be at least 1, got " + std::to_string(v));
  if (v > lim_.max_dimension)
    fail(o.ptr(key),
         std::string(key) + " " + std::to_string(v) + " exceeds the limit of " + std::to_string(lim_.max_dimension) +
             " pixels",
         Kind::TooLarge);
  return static_cast<int>(v);
}

void Parser::parseCamera(const json& j, const std::string& ptr) {
  Obj o(j, ptr, "camera");
  CameraDesc& c = desc_.camera;
  // The type decides the valid fields, so read it before declaring them.
  if (j.is_object() && j.contains("type")) {
    const json& t = j["type"];
    if (t.is_string() && t.get<std::string>() == "gltf") {
      // Resolved after the shapes are imported (resolveGltfCamera).
      o.allow({"type", "shape", "camera"});
      gltfCamera_.shape = readInteger(o.require("shape"), o.ptr("shape"));
      gltfCamera_.camera = o.getInteger("camera", 0);
      if (gltfCamera_.camera < 0)
        fail(o.ptr("camera"), "camera must be >= 0, got " + std::to_string(gltfCamera_.camera));
      gltfCamera_.ptr = ptr;
      gltfCamera_.given = true;
      return;
    }
    if (t.is_string() && !std::any_of(kCameras.begin(), kCameras.end(), [&](const auto& e) { return e.first == t.get<std::string>(); }))
      fail(at(ptr, "type"), "unknown camera type '" + t.get<std::string>() + "'; valid: " + std::string(kCameraTypes));
    c.type = readEnum(t, at(ptr, "type"), "camera type", kCameras);
  }
  if (c.type == CameraType::Perspective)
    o.allow({"type", "position", "look_at", "up", "fov_y", "near", "far"});
  else
    o.allow({"type", "position", "look_at", "up", "height", "near", "far"});

  c.position = o.getVec3("position", c.position);
  c.look_at = o.getVec3("look_at", c.look_at);
  c.up = o.getVec3("up", c.up);
  if (c.type == CameraType::Perspective) {
    c.fov_y = o.getFloat("fov_y", c.fov_y);
    if (!(c.fov_y > 0.f && c.fov_y < 180.f))
      fail(o.ptr("fov_y"), "fov_y must be in (0, 180) degrees, got " + fmt(c.fov_y));
  } else {
    c.height = o.getFloat("height", c.height);
    if (!(c.height > 0.f)) fail(o.ptr("height"), "height must be > 0, got " + fmt(c.height));
  }
  c.near = o.getFloat("near", c.near);
  c.far = o.getFloat("far", c.far);
  c.near_given = o.has("near");
  c.far_given = o.has("far");
  if (!(c.near > 0.f)) fail(o.ptr("near"), "near must be > 0, got " + fmt(c.near));
  if (!(c.far > c.near))
    fail(o.ptr(o.has("far") ? "far" : "near"),
         "far (" + fmt(c.far) + ") must be greater than near (" + fmt(c.near) + ")");

  const DVec3 dir = DVec3(c.look_at) - DVec3(c.position);
  const double dirLen = glm::length(dir);
  if (!(dirLen > 0.0) || dirLen < 1e-7 * std::max(1.0, double(glm::length(c.position))))
    fail(o.ptr("look_at"), "look_at must differ from position (the view direction is undefined)");
  const double upLen = glm::length(DVec3(c.up));
  if (!(upLen > 1e-12)) fail(o.ptr("up"), "up must be a non-zero vector");
  const double sinAngle = glm::length(glm::cross(dir / dirLen, DVec3(c.up) / upLen));
  if (sinAngle < 1e-6)
    fail(o.ptr("up"), "up is parallel to the view direction (look_at - position); the camera roll is undefined");
}

void Parser::parseRender(const json& j, const std::string& ptr, RenderSettings& r) {
  Obj o(j, ptr, "render settings");
  o.allow({"mode", "spp", "max_depth", "seed", "seconds", "target_error", "msaa", "shading", "sampler",
           "light_sampling", "rr_depth", "clamp", "adaptive", "cull_backfaces", "shadow_map_size", "plan",
           "denoise"});
  if (const json* v = o.find("mode")) r.mode = readEnum(*v, o.ptr("mode"), "render mode", kModes);
  if (const json* v = o.find("spp")) {
    const std::int64_t spp = readInteger(*v, o.ptr("spp"));
    if (spp < 1) fail(o.ptr("spp"), "spp must be at least 1, got " + std::to_string(spp));
    if (spp > lim_.max_spp)
      fail(o.ptr("spp"), "spp " + std::to_string(spp) + " exceeds the limit of " + std::to_string(lim_.max_spp),
           Kind::TooLarge);
    r.spp = static_cast<int>(spp);
  }
  r.max_depth = boundedInt(o, "max_depth", r.max_depth, 0, limits::kMaxDepth, true);
  if (const json* v = o.find("seed")) {
    if (v->is_number_unsigned())
      r.seed = v->get<std::uint64_t>();
    else {
      const std::int64_t s = readInteger(*v, o.ptr("seed"));
      if (s < 0) fail(o.ptr("seed"), "seed must be a non-negative integer");
      r.seed = static_cast<std::uint64_t>(s);
    }
  }
  if (const json* v = o.find("seconds")) {
    const double s = readNumber(*v, o.ptr("seconds"));
    if (!(s > 0)) fail(o.ptr("seconds"), "seconds must be > 0, got " + fmt(s));
    if (s > limits::kMaxSeconds)
      fail(o.ptr("seconds"), "seconds exceeds the limit of " + fmt(limits::kMaxSeconds), Kind::TooLarge);
    r.seconds = s;
  }
  if (const json* v = o.find("target_error")) {
    const double e = readNumber(*v, o.ptr("target_error"));
    if (!(e > 0)) fail(o.ptr("target_error"), "target_error must be > 0, got " + fmt(e));
    r.target_error = e;
  }
  if (const json* v = o.find("msaa")) {
    const std::int64_t m = readInteger(*v, o.ptr("msaa"));
    if (m != 1 && m != 4 && m != 16) fail(o.ptr("msaa"), "msaa must be 1, 4 or 16, got " + std::to_string(m));
    r.msaa = static_cast<int>(m);
  }
  if (const json* v = o.find("shading")) r.shading = readEnum(*v, o.ptr("shading"), "shading", kShading);
  if (const json* v = o.find("sampler")) r.sampler = readEnum(*v, o.ptr("sampler"), "sampler", kSamplers);
  if (const json* v = o.find("light_sampling"))
    r.light_sampling = readEnum(*v, o.ptr("light_sampling"), "light sampling strategy", kStrategies);
  r.rr_depth = boundedInt(o, "rr_depth", r.rr_depth, 0, limits::kMaxDepth, true);
  if (const json* v = o.find("clamp")) {
    const float c = readFloat(*v, o.ptr("clamp"));
    if (!(c > 0.f)) fail(o.ptr("clamp"), "clamp must be > 0, got " + fmt(c));
    r.clamp = c;
  }
  if (const json* v = o.find("adaptive")) r.adaptive = parseAdaptive(*v, o.ptr("adaptive"));
  r.cull_backfaces = o.getBool("cull_backfaces", r.cull_backfaces);
  r.shadow_map_size = boundedInt(o, "shadow_map_size", r.shadow_map_size, 16, limits::kMaxTextureDimension, true);
  if (const json* v = o.find("plan")) r.plan = readEnum(*v, o.ptr("plan"), "plan", kPlans);
  r.denoise = o.getBool("denoise", r.denoise);
}

// `true` (the defaults), `false` (off) or {"threshold", "min_spp"}.
std::optional<AdaptiveSettings> Parser::parseAdaptive(const json& j, const std::string& ptr) {
  if (j.is_boolean()) return j.get<bool>() ? std::optional<AdaptiveSettings>(AdaptiveSettings{}) : std::nullopt;
  Obj o(j, ptr, "adaptive sampling settings (or true / false)");
  o.allow({"threshold", "min_spp"});
  AdaptiveSettings a;
  if (const json* v = o.find("threshold")) {
    a.threshold = readNumber(*v, o.ptr("threshold"));
    if (!(a.threshold > 0) || a.threshold > 10)
      fail(o.ptr("threshold"), "threshold must be in (0, 10], got " + fmt(a.threshold));
  }
  if (o.has("min_spp")) {
    a.min_spp = boundedInt(o, "min_spp", 0, 1, lim_.max_spp, true);
  }
  return a;
}

// An integer in [lo, hi]; above hi is TooLarge when `hiIsLimit` (a resource limit), else Invalid.
int Parser::boundedInt(const Obj& o, std::string_view key, int def, int lo, int hi, bool hiIsLimit) {
  const std::int64_t v = o.getInteger(key, def);
  if (v < lo)
    fail(o.ptr(key), std::string(key) + " must be at least " + std::to_string(lo) + ", got " + std::to_string(v));
  if (v > hi)
    fail(o.ptr(key), std::string(key) + " " + std::to_string(v) + " exceeds the limit of " + std::to_string(hi),
         hiIsLimit ? Kind::TooLarge : Kind::Invalid);
  return static_cast<int>(v);
}

}  // namespace lucent::parse

namespace lucent {

using namespace parse;

RenderMode parseRenderMode(std::string_view name) {
  return readEnum(json(std::string(name)), "/render/mode", "render mode", kModes);
}
std::string_view renderModeName(RenderMode mode) { return enumName(mode, kModes); }
std::string_view shadingName(ShadingFrequency shading) { return enumName(shading, kShading); }
std::string_view samplerName(SamplerType sampler) { return enumName(sampler, kSamplers); }
std::string_view lightStrategyName(LightStrategy strategy) { return enumName(strategy, kStrategies); }
std::string_view planModeName(PlanMode plan) { return enumName(plan, kPlans); }

std::string renderSettingsToJson(const RenderSettings& r) {
  json j = json::object();
  j["mode"] = renderModeName(r.mode);
  j["spp"] = r.spp;
  j["max_depth"] = r.max_depth;
  j["seed"] = r.seed;
  if (r.seconds) j["seconds"] = *r.seconds;
  if (r.target_error) j["target_error"] = *r.target_error;
  j["msaa"] = r.msaa;
  j["shading"] = shadingName(r.shading);
  j["sampler"] = samplerName(r.sampler);
  j["light_sampling"] = lightStrategyName(r.light_sampling);
  j["rr_depth"] = r.rr_depth;
  if (r.clamp) j["clamp"] = *r.clamp;
  if (r.adaptive) {
    json a = {{"threshold", r.adaptive->threshold}};
    if (r.adaptive->min_spp > 0) a["min_spp"] = r.adaptive->min_spp;
    j["adaptive"] = a;
  }
  j["cull_backfaces"] = r.cull_backfaces;
  j["shadow_map_size"] = r.shadow_map_size;
  j["plan"] = planModeName(r.plan);
  j["denoise"] = r.denoise;
  return j.dump();
}

}  // namespace lucent
