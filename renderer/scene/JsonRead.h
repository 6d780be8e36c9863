#pragma once
// The scene parser's strict JSON readers, shared by its section files (Parse*.cpp): JSON pointers
// (RFC 6901), typed scalar readers that range-check where they read, the strict object reader and the
// enum name tables. Internal to renderer/scene: nlohmann/json is included only by the parser's files.
#include <nlohmann/json.hpp>

#include <array>
#include <cfloat>
#include <cmath>
#include <fstream>
#include <map>
#include <set>
#include <sstream>
#include <system_error>
#include <utility>

#include "renderer/core/Error.h"
#include "renderer/core/Limits.h"
#include "renderer/geometry/Camera.h"
#include "renderer/geometry/Degenerate.h"
#include "renderer/geometry/MeshImport.h"
#include "renderer/geometry/MeshProcessing.h"
#include "renderer/geometry/Transform.h"
#include "renderer/scene/SceneDesc.h"

namespace lucent::parse {

using json = nlohmann::json;
namespace fs = std::filesystem;
using Kind = SceneError::Kind;

// ---------------------------------------------------------------------------------------------------
// JSON pointers (RFC 6901)

inline std::string escapeToken(std::string_view token) {
  std::string out;
  out.reserve(token.size());
  for (char c : token) {
    if (c == '~')
      out += "~0";
    else if (c == '/')
      out += "~1";
    else
      out += c;
  }
  return out;
}
inline std::string at(const std::string& ptr, std::string_view key) { return ptr + "/" + escapeToken(key); }
inline std::string at(const std::string& ptr, std::size_t index) {
  std::string out = ptr;
  out += '/';
  out += std::to_string(index);
  return out;
}

[[noreturn]] inline void fail(const std::string& ptr, const std::string& message, Kind kind = Kind::Invalid) {
  throw SceneError(ptr, message, kind);
}

inline std::string typeName(const json& j) {
  switch (j.type()) {
    case json::value_t::null: return "null";
    case json::value_t::object: return "an object";
    case json::value_t::array: return "an array";
    case json::value_t::string: return "a string";
    case json::value_t::boolean: return "a boolean";
    case json::value_t::number_integer:
    case json::value_t::number_unsigned:
    case json::value_t::number_float: return "a number";
    default: return "an unsupported value";
  }
}

inline std::string joinNames(std::initializer_list<std::string_view> names) {
  std::string out;
  for (auto n : names) {
    if (!out.empty()) out += ", ";
    out += n;
  }
  return out;
}

inline std::string fmt(double v) {
  std::ostringstream s;
  s.precision(9);
  s << v;
  return s.str();
}

// ---------------------------------------------------------------------------------------------------
// Scalar readers. Each takes the value and its pointer and either returns a checked value or throws.

inline double readNumber(const json& j, const std::string& ptr) {
  if (!j.is_number()) fail(ptr, "expected a number, got " + typeName(j));
  const double v = j.get<double>();
  if (!std::isfinite(v)) fail(ptr, "number is not finite");
  return v;
}

// A float parameter: finite as a double AND representable as a float (1e39 would become +inf).
inline float readFloat(const json& j, const std::string& ptr) {
  const double v = readNumber(j, ptr);
  if (std::abs(v) > static_cast<double>(FLT_MAX)) fail(ptr, "number " + fmt(v) + " is out of the float range");
  return static_cast<float>(v);
}

// An integer: a JSON integer, or a float with an integral value (64.0). Range is checked by the caller
// on the 64-bit value, so 1e12 never wraps into a small int.
inline std::int64_t readInteger(const json& j, const std::string& ptr) {
  if (j.is_number_integer() && !j.is_number_unsigned()) return j.get<std::int64_t>();
  if (j.is_number_unsigned()) {
    const auto u = j.get<std::uint64_t>();
    return u > static_cast<std::uint64_t>(INT64_MAX) ? INT64_MAX : static_cast<std::int64_t>(u);
  }
  if (j.is_number_float()) {
    const double v = j.get<double>();
    if (!std::isfinite(v)) fail(ptr, "number is not finite");
    if (v != std::floor(v)) fail(ptr, "expected an integer, got " + fmt(v));
    if (v >= 9.2e18) return INT64_MAX;
    if (v <= -9.2e18) return INT64_MIN;
    return static_cast<std::int64_t>(v);
  }
  fail(ptr, "expected an integer, got " + typeName(j));
}

inline bool readBool(const json& j, const std::string& ptr) {
  if (!j.is_boolean()) fail(ptr, "expected true or false, got " + typeName(j));
  return j.get<bool>();
}

inline const std::string& readString(const json& j, const std::string& ptr) {
  if (!j.is_string()) fail(ptr, "expected a string, got " + typeName(j));
  return j.get_ref<const std::string&>();
}

inline const json& readArray(const json& j, const std::string& ptr) {
  if (!j.is_array()) fail(ptr, "expected an array, got " + typeName(j));
  return j;
}

inline Vec3 readVec3(const json& j, const std::string& ptr, double maxAbs = limits::kMaxCoordinate) {
  readArray(j, ptr);
  if (j.size() != 3) fail(ptr, "expected 3 numbers, got " + std::to_string(j.size()));
  Vec3 v;
  for (int i = 0; i < 3; ++i) {
    const std::string p = at(ptr, static_cast<std::size_t>(i));
    v[i] = readFloat(j[static_cast<std::size_t>(i)], p);
    if (std::abs(v[i]) > maxAbs) fail(p, "magnitude " + fmt(v[i]) + " exceeds " + fmt(maxAbs));
  }
  return v;
}

inline DVec3 readDVec3(const json& j, const std::string& ptr) {
  readArray(j, ptr);
  if (j.size() != 3) fail(ptr, "expected 3 numbers, got " + std::to_string(j.size()));
  DVec3 v;
  for (int i = 0; i < 3; ++i) v[i] = readNumber(j[static_cast<std::size_t>(i)], at(ptr, static_cast<std::size_t>(i)));
  return v;
}

// An RGB triple with every component in [lo, hi].
inline Color readColor(const json& j, const std::string& ptr, float lo, float hi, const char* what) {
  readArray(j, ptr);
  if (j.size() != 3) fail(ptr, "expected an RGB triple (3 numbers), got " + std::to_string(j.size()) + " values");
  Color c;
  for (int i = 0; i < 3; ++i) {
    const std::string p = at(ptr, static_cast<std::size_t>(i));
    c[i] = readFloat(j[static_cast<std::size_t>(i)], p);
    if (c[i] < lo || c[i] > hi) {
      if (hi == FLT_MAX) fail(p, std::string(what) + " must be >= " + fmt(lo) + ", got " + fmt(c[i]));
      fail(p, std::string(what) + " must be in [" + fmt(lo) + ", " + fmt(hi) + "], got " + fmt(c[i]));
    }
  }
  return c;
}

// ---------------------------------------------------------------------------------------------------
// Strict object reader: the valid field names are declared once; any other key is an error that lists
// them. Lookups of undeclared names are programming errors (LUCENT_CHECK), which keeps the declared
// list and the code that reads it from drifting apart.

class Obj {
 public:
  Obj(const json& j, std::string ptr, std::string what) : j_(j), ptr_(std::move(ptr)), what_(std::move(what)) {
    if (!j_.is_object()) fail(ptr_, "expected " + what_ + " (an object), got " + typeName(j_));
  }

  // Declares the valid field names and rejects every other key.
  void allow(std::initializer_list<std::string_view> names) {
    allowed_ = names;
    for (const auto& [key, value] : j_.items()) {
      bool ok = false;
      for (auto n : allowed_) ok = ok || key == n;
      if (!ok) fail(at(ptr_, key), "unknown field '" + key + "' in " + what_ + "; valid fields: " + joinNames(names));
    }
  }

  const json* find(std::string_view key) const {
    checkDeclared(key);
    auto it = j_.find(key);
    return it == j_.end() ? nullptr : &*it;
  }
  const json& require(std::string_view key) const {
    const json* v = find(key);
    // The pointer names the absent member (RFC 6901 allows that), so the message lands where it belongs.
    if (!v) fail(at(ptr_, key), "missing required field '" + std::string(key) + "' in " + what_);
    return *v;
  }
  bool has(std::string_view key) const { return find(key) != nullptr; }
  std::string ptr(std::string_view key) const { return at(ptr_, key); }
  const std::string& ptr() const { return ptr_; }
  const std::string& what() const { return what_; }

  // Typed optional fields: return the default when absent.
  float getFloat(std::string_view key, float def) const {
    const json* v = find(key);
    return v ? readFloat(*v, ptr(key)) : def;
  }
  std::int64_t getInteger(std::string_view key, std::int64_t def) const {
    const json* v = find(key);
    return v ? readInteger(*v, ptr(key)) : def;
  }
  bool getBool(std::string_view key, bool def) const {
    const json* v = find(key);
    return v ? readBool(*v, ptr(key)) : def;
  }
  Vec3 getVec3(std::string_view key, Vec3 def) const {
    const json* v = find(key);
    return v ? readVec3(*v, ptr(key)) : def;
  }

 private:
  void checkDeclared(std::string_view key) const {
    bool ok = false;
    for (auto n : allowed_) ok = ok || key == n;
    LUCENT_CHECK(ok, "scene parser reads undeclared field " + std::string(key));
  }
  const json& j_;
  std::string ptr_;
  std::string what_;
  std::vector<std::string_view> allowed_;
};

// Enum from a string field, with the valid names in the error.
template <typename E, std::size_t N>
E readEnum(const json& j, const std::string& ptr, const char* what,
           const std::array<std::pair<std::string_view, E>, N>& table) {
  const std::string& s = readString(j, ptr);
  for (const auto& [name, value] : table)
    if (s == name) return value;
  std::string valid;
  for (const auto& [name, value] : table) valid += (valid.empty() ? "" : ", ") + std::string(name);
  fail(ptr, "unknown " + std::string(what) + " '" + s + "'; valid: " + valid);
}

template <typename E, std::size_t N>
std::string_view enumName(E value, const std::array<std::pair<std::string_view, E>, N>& table) {
  for (const auto& [name, v] : table)
    if (v == value) return name;
  return "?";
}

constexpr std::array<std::pair<std::string_view, RenderMode>, 4> kModes{{{"path", RenderMode::Path},
                                                                         {"whitted", RenderMode::Whitted},
                                                                         {"raster", RenderMode::Raster},
                                                                         {"auto", RenderMode::Auto}}};
constexpr std::array<std::pair<std::string_view, ShadingFrequency>, 3> kShading{
    {{"flat", ShadingFrequency::Flat}, {"gouraud", ShadingFrequency::Gouraud}, {"phong", ShadingFrequency::Phong}}};
constexpr std::array<std::pair<std::string_view, SamplerType>, 2> kSamplers{
    {{"sobol", SamplerType::Sobol}, {"independent", SamplerType::Independent}}};
constexpr std::array<std::pair<std::string_view, LightStrategy>, 3> kStrategies{
    {{"mis", LightStrategy::Mis}, {"bsdf", LightStrategy::Bsdf}, {"light", LightStrategy::Light}}};
constexpr std::array<std::pair<std::string_view, PlanMode>, 2> kPlans{
    {{"auto", PlanMode::Auto}, {"full", PlanMode::Full}}};
constexpr std::array<std::pair<std::string_view, TextureFilter>, 4> kFilters{{{"nearest", TextureFilter::Nearest},
                                                                              {"bilinear", TextureFilter::Bilinear},
                                                                              {"bicubic", TextureFilter::Bicubic},
                                                                              {"trilinear", TextureFilter::Trilinear}}};
constexpr std::array<std::pair<std::string_view, CameraType>, 2> kCameras{
    {{"perspective", CameraType::Perspective}, {"orthographic", CameraType::Orthographic}}};
// The camera types of the document: Lucent's own, and "gltf" (a camera taken from a glTF shape's file).
constexpr std::string_view kCameraTypes = "perspective, orthographic, gltf";
constexpr std::array<std::pair<std::string_view, MaterialType>, 5> kMaterials{
    {{"diffuse", MaterialType::Diffuse},
     {"phong", MaterialType::Phong},
     {"mirror", MaterialType::Mirror},
     {"dielectric", MaterialType::Dielectric},
     {"microfacet", MaterialType::Microfacet}}};
constexpr std::array<std::pair<std::string_view, LightType>, 4> kLights{{{"point", LightType::Point},
                                                                         {"spot", LightType::Spot},
                                                                         {"directional", LightType::Directional},
                                                                         {"environment", LightType::Environment}}};

// ---------------------------------------------------------------------------------------------------
// Files: confined to the base folder.

inline bool isInside(const fs::path& root, const fs::path& p) {
  auto q = p.begin();
  for (auto r = root.begin(); r != root.end(); ++r) {
    if (r->empty()) continue;  // trailing separator of a folder path
    if (q == p.end() || *r != *q) return false;
    ++q;
  }
  return true;
}

}  // namespace lucent::parse
