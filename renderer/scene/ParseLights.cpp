// The scene parser's lights section.
#include "renderer/scene/Parser.h"

namespace lucent::parse {

Vec3 Parser::readDirection(const json& j, const std::string& ptr) {
  const Vec3 d = readVec3(j, ptr);
  if (!(glm::length(DVec3(d)) > 1e-12)) fail(ptr, "direction must be a non-zero vector");
  return Vec3(glm::normalize(DVec3(d)));
}

void Parser::parseLights(const json& j, const std::string& ptr) {
  readArray(j, ptr);
  if (j.size() > static_cast<std::size_t>(limits::kMaxLights))
    fail(ptr, std::to_string(j.size()) + " lights exceed the limit of " + std::to_string(limits::kMaxLights),
         Kind::TooLarge);
  bool environment = false;
  for (std::size_t i = 0; i < j.size(); ++i) {
    const std::string lp = at(ptr, i);
    Obj o(j[i], lp, "light");
    if (!j[i].contains("type"))
      fail(at(lp, "type"), "missing required field 'type' in light; valid types: point, spot, directional, environment");
    LightDesc l;
    l.type = readEnum(j[i]["type"], at(lp, "type"), "light type", kLights);
    switch (l.type) {
      case LightType::Point:
        o.allow({"type", "position", "intensity", "shadows", "radius"});
        l.position = readVec3(o.require("position"), o.ptr("position"));
        l.intensity = readColor(o.require("intensity"), o.ptr("intensity"), 0.f, FLT_MAX, "intensity");
        break;
      case LightType::Spot: {
        o.allow({"type", "position", "direction", "intensity", "inner_angle", "outer_angle", "shadows", "radius"});
        l.position = readVec3(o.require("position"), o.ptr("position"));
        l.direction = readDirection(o.require("direction"), o.ptr("direction"));
        l.intensity = readColor(o.require("intensity"), o.ptr("intensity"), 0.f, FLT_MAX, "intensity");
        // Degrees, like fov_y; KHR_lights_punctual's ranges: 0 <= inner <= outer <= 90.
        const float outer = o.getFloat("outer_angle", 45.f);
        if (!(outer > 0.f && outer <= 90.f))
          fail(o.ptr("outer_angle"), "outer_angle must be in (0, 90] degrees, got " + fmt(outer));
        const float inner = o.getFloat("inner_angle", 0.f);
        if (!(inner >= 0.f && inner <= outer))
          fail(o.ptr("inner_angle"),
               "inner_angle must be in [0, outer_angle] = [0, " + fmt(outer) + "] degrees, got " + fmt(inner));
        l.inner_angle = float(glm::radians(double(inner)));
        l.outer_angle = float(glm::radians(double(outer)));
        break;
      }
      case LightType::Directional: {
        o.allow({"type", "direction", "irradiance", "shadows", "radius"});
        l.direction = readDirection(o.require("direction"), o.ptr("direction"));
        l.irradiance = readColor(o.require("irradiance"), o.ptr("irradiance"), 0.f, FLT_MAX, "irradiance");
        break;
      }
      case LightType::Environment:
        o.allow({"type", "radiance", "shadows"});
        if (environment) fail(lp, "only one environment light is allowed");
        environment = true;
        l.radiance = readColor(o.require("radiance"), o.ptr("radiance"), 0.f, FLT_MAX, "radiance");
        break;
    }
    l.shadows = o.getBool("shadows", l.shadows);
    if (l.type != LightType::Environment) {
      l.radius = o.getFloat("radius", l.radius);
      if (!(l.radius >= 0.f)) fail(o.ptr("radius"), "radius must be >= 0, got " + fmt(l.radius));
    }
    desc_.lights.push_back(l);
  }
  // With the glTF files' lights (appended before these) the scene still keeps the limit.
  if (desc_.lights.size() > static_cast<std::size_t>(limits::kMaxLights))
    fail(ptr, "the document's and the glTF files' lights exceed the limit of " + std::to_string(limits::kMaxLights),
         Kind::TooLarge);
}

}  // namespace lucent::parse
