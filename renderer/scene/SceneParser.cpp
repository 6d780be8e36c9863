// Strict scene parser (CONTRACT §2, docs/scene-format.md).
//
// Design: the document is parsed by nlohmann-json with a callback that (a) refuses nesting deeper than
// the limit before the DOM grows deeper and (b) tracks the JSON pointer of the value being read, so
// that a lexer-level failure such as `1e400` (number overflow) is still reported at its pointer.
// The DOM is then walked by small strict readers: every object declares its valid field names up front
// (pbrt's ReportUnused / Mitsuba's unqueried(), but checked first so a typo is reported as a typo and
// not as the missing field it was meant to be), and every value is range-checked where it is read.
#include "renderer/scene/SceneParser.h"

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
#include "renderer/geometry/Camera.h"
#include "renderer/geometry/Degenerate.h"
#include "renderer/geometry/MeshImport.h"
#include "renderer/geometry/MeshProcessing.h"
#include "renderer/geometry/Transform.h"

namespace lucent {
namespace {

using json = nlohmann::json;
namespace fs = std::filesystem;
using Kind = SceneError::Kind;

// ---------------------------------------------------------------------------------------------------
// JSON pointers (RFC 6901)

std::string escapeToken(std::string_view token) {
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
std::string at(const std::string& ptr, std::string_view key) { return ptr + "/" + escapeToken(key); }
std::string at(const std::string& ptr, std::size_t index) {
  std::string out = ptr;
  out += '/';
  out += std::to_string(index);
  return out;
}

[[noreturn]] void fail(const std::string& ptr, const std::string& message, Kind kind = Kind::Invalid) {
  throw SceneError(ptr, message, kind);
}

std::string typeName(const json& j) {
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

std::string joinNames(std::initializer_list<std::string_view> names) {
  std::string out;
  for (auto n : names) {
    if (!out.empty()) out += ", ";
    out += n;
  }
  return out;
}

std::string fmt(double v) {
  std::ostringstream s;
  s.precision(9);
  s << v;
  return s.str();
}

// ---------------------------------------------------------------------------------------------------
// Scalar readers. Each takes the value and its pointer and either returns a checked value or throws.

double readNumber(const json& j, const std::string& ptr) {
  if (!j.is_number()) fail(ptr, "expected a number, got " + typeName(j));
  const double v = j.get<double>();
  if (!std::isfinite(v)) fail(ptr, "number is not finite");
  return v;
}

// A float parameter: finite as a double AND representable as a float (1e39 would become +inf).
float readFloat(const json& j, const std::string& ptr) {
  const double v = readNumber(j, ptr);
  if (std::abs(v) > static_cast<double>(FLT_MAX)) fail(ptr, "number " + fmt(v) + " is out of the float range");
  return static_cast<float>(v);
}

// An integer: a JSON integer, or a float with an integral value (64.0). Range is checked by the caller
// on the 64-bit value, so 1e12 never wraps into a small int.
std::int64_t readInteger(const json& j, const std::string& ptr) {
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

bool readBool(const json& j, const std::string& ptr) {
  if (!j.is_boolean()) fail(ptr, "expected true or false, got " + typeName(j));
  return j.get<bool>();
}

const std::string& readString(const json& j, const std::string& ptr) {
  if (!j.is_string()) fail(ptr, "expected a string, got " + typeName(j));
  return j.get_ref<const std::string&>();
}

const json& readArray(const json& j, const std::string& ptr) {
  if (!j.is_array()) fail(ptr, "expected an array, got " + typeName(j));
  return j;
}

Vec3 readVec3(const json& j, const std::string& ptr, double maxAbs = limits::kMaxCoordinate) {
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

DVec3 readDVec3(const json& j, const std::string& ptr) {
  readArray(j, ptr);
  if (j.size() != 3) fail(ptr, "expected 3 numbers, got " + std::to_string(j.size()));
  DVec3 v;
  for (int i = 0; i < 3; ++i) v[i] = readNumber(j[static_cast<std::size_t>(i)], at(ptr, static_cast<std::size_t>(i)));
  return v;
}

// An RGB triple with every component in [lo, hi].
Color readColor(const json& j, const std::string& ptr, float lo, float hi, const char* what) {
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

bool isInside(const fs::path& root, const fs::path& p) {
  auto q = p.begin();
  for (auto r = root.begin(); r != root.end(); ++r) {
    if (r->empty()) continue;  // trailing separator of a folder path
    if (q == p.end() || *r != *q) return false;
    ++q;
  }
  return true;
}

// ---------------------------------------------------------------------------------------------------
// Parse-time pointer tracking for errors raised inside nlohmann's lexer (number overflow) and the depth
// limit. Frames mirror the containers currently open.

struct PointerTracker {
  struct Frame {
    bool array = false;
    std::size_t count = 0;       // arrays: elements completed so far = index of the element being read
    std::string key;             // objects: the key being read
    std::set<std::string> keys;  // objects: keys seen so far (duplicates are errors)
  };
  std::vector<Frame> frames;

  void completed() {
    if (!frames.empty() && frames.back().array) ++frames.back().count;
  }
  std::string pointer() const {
    std::string p;
    for (const auto& f : frames) {
      p += '/';
      p += f.array ? std::to_string(f.count) : escapeToken(f.key);
    }
    return p;
  }
};

// ---------------------------------------------------------------------------------------------------

struct MeshModifiers {
  int subdivide = 0;
  float simplify = 1.f;
  bool simplifyGiven = false;
};

class Parser {
 public:
  explicit Parser(const ParseOptions& options) : opt_(options), lim_(options.limits) {
    if (!options.base_dir.empty()) {
      std::error_code ec;
      root_ = fs::weakly_canonical(fs::absolute(options.base_dir, ec), ec);
      if (ec) root_.clear();
    }
  }

  SceneDesc parse(const json& doc) {
    Obj o(doc, "", "the scene document");
    o.allow({"film", "camera", "render", "materials", "shapes", "lights", "description"});
    if (const json* d = o.find("description")) readString(*d, o.ptr("description"));
    desc_.base_dir = root_;
    if (const json* f = o.find("film")) parseFilm(*f, o.ptr("film"));
    if (const json* c = o.find("camera")) parseCamera(*c, o.ptr("camera"));
    if (const json* r = o.find("render")) parseRender(*r, o.ptr("render"), desc_.render);
    if (const json* m = o.find("materials")) parseMaterials(*m, o.ptr("materials"));
    if (const json* s = o.find("shapes")) parseShapes(*s, o.ptr("shapes"));
    if (const json* l = o.find("lights")) parseLights(*l, o.ptr("lights"));
    resolveGltfCamera(o.find("shapes"));
    fitDepthRange(desc_.camera, desc_.shapes);
    return std::move(desc_);
  }

  // --- film, camera, render ------------------------------------------------------------------------

  void parseFilm(const json& j, const std::string& ptr) {
    Obj o(j, ptr, "film");
    o.allow({"width", "height"});
    desc_.film.width = dimension(o, "width", desc_.film.width);
    desc_.film.height = dimension(o, "height", desc_.film.height);
    const std::int64_t pixels = std::int64_t(desc_.film.width) * desc_.film.height;
    if (pixels > lim_.max_pixels)
      fail(ptr, "film has " + std::to_string(pixels) + " pixels; the limit is " + std::to_string(lim_.max_pixels),
           Kind::TooLarge);
  }

  int dimension(const Obj& o, std::string_view key, int def) {
    const std::int64_t v = o.getInteger(key, def);
    if (v < 1) fail(o.ptr(key), std::string(key) + " must be at least 1, got " + std::to_string(v));
    if (v > lim_.max_dimension)
      fail(o.ptr(key),
           std::string(key) + " " + std::to_string(v) + " exceeds the limit of " + std::to_string(lim_.max_dimension) +
               " pixels",
           Kind::TooLarge);
    return static_cast<int>(v);
  }

  void parseCamera(const json& j, const std::string& ptr) {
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

  void parseRender(const json& j, const std::string& ptr, RenderSettings& r) {
    Obj o(j, ptr, "render settings");
    o.allow({"mode", "spp", "max_depth", "seed", "seconds", "target_error", "msaa", "shading", "sampler",
             "light_sampling", "rr_depth", "clamp", "cull_backfaces", "shadow_map_size", "plan"});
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
    r.cull_backfaces = o.getBool("cull_backfaces", r.cull_backfaces);
    r.shadow_map_size = boundedInt(o, "shadow_map_size", r.shadow_map_size, 16, limits::kMaxTextureDimension, true);
    if (const json* v = o.find("plan")) r.plan = readEnum(*v, o.ptr("plan"), "plan", kPlans);
  }

  // An integer in [lo, hi]; above hi is TooLarge when `hiIsLimit` (a resource limit), else Invalid.
  int boundedInt(const Obj& o, std::string_view key, int def, int lo, int hi, bool hiIsLimit) {
    const std::int64_t v = o.getInteger(key, def);
    if (v < lo)
      fail(o.ptr(key), std::string(key) + " must be at least " + std::to_string(lo) + ", got " + std::to_string(v));
    if (v > hi)
      fail(o.ptr(key), std::string(key) + " " + std::to_string(v) + " exceeds the limit of " + std::to_string(hi),
           hiIsLimit ? Kind::TooLarge : Kind::Invalid);
    return static_cast<int>(v);
  }

  // --- files and colours ---------------------------------------------------------------------------

  // A `file` value: a relative path that stays inside the base folder (after resolving symlinks).
  fs::path resolveFile(const json& j, const std::string& ptr, bool mustExist) {
    const std::string& s = readString(j, ptr);
    if (s.empty()) fail(ptr, "file path is empty");
    for (unsigned char ch : s)
      if (ch < 0x20) fail(ptr, "file path contains a control character");
    const fs::path rel(s);
    if (rel.is_absolute() || rel.has_root_directory() || rel.has_root_name())
      fail(ptr, "absolute paths are not allowed ('" + s + "'); give a path relative to the scene's folder");
    if (root_.empty()) fail(ptr, "file references need an asset folder, and none is configured");
    std::error_code ec;
    const fs::path lexical = root_ / rel;
    const fs::path full = fs::weakly_canonical(lexical, ec);
    if (ec) fail(ptr, "cannot resolve '" + s + "': " + ec.message());
    // weakly_canonical follows symlinks, so a link inside the folder pointing out of it lands here too.
    if (!isInside(root_, full)) fail(ptr, "'" + s + "' is outside the scene's folder");
    if (fs::is_symlink(fs::symlink_status(lexical, ec)) && !fs::exists(fs::status(lexical, ec)))
      fail(ptr, "'" + s + "' is a dangling symbolic link");
    if (mustExist) checkAsset(full, ptr, s);
    return full;
  }

  void checkAsset(const fs::path& full, const std::string& ptr, const std::string& shown) {
    std::error_code ec;
    if (!fs::is_regular_file(full, ec)) fail(ptr, "file '" + shown + "' not found");
    const auto size = fs::file_size(full, ec);
    if (ec) fail(ptr, "cannot read '" + shown + "': " + ec.message());
    if (size > limits::kMaxAssetBytes)
      fail(ptr,
           "file '" + shown + "' has " + std::to_string(size) + " bytes; the limit is " +
               std::to_string(limits::kMaxAssetBytes),
           Kind::TooLarge);
  }

  void countTexture(const fs::path& file, const std::string& ptr) {
    textureFiles_.insert(file.string());
    if (textureFiles_.size() > static_cast<std::size_t>(limits::kMaxTextures))
      fail(ptr, "more than " + std::to_string(limits::kMaxTextures) + " texture files", Kind::TooLarge);
  }

  // A colour parameter: an RGB triple in [0, 1], an image texture or a checker.
  ColorDesc parseColor(const json& j, const std::string& ptr) {
    ColorDesc c;
    if (j.is_array()) {
      c.kind = ColorDesc::Kind::Constant;
      c.value = readColor(j, ptr, 0.f, 1.f, "reflectance");
      return c;
    }
    if (!j.is_object()) fail(ptr, "expected an RGB triple or a texture object, got " + typeName(j));
    Obj o(j, ptr, "texture");
    o.allow({"file", "checker", "filter"});
    if (const json* f = o.find("filter")) c.filter = readEnum(*f, o.ptr("filter"), "texture filter", kFilters);
    const json* file = o.find("file");
    const json* checker = o.find("checker");
    if (file && checker) fail(ptr, "a texture has either 'file' or 'checker', not both");
    if (!file && !checker) fail(ptr, "a texture needs 'file' or 'checker'");
    if (file) {
      c.kind = ColorDesc::Kind::Image;
      c.file = resolveFile(*file, o.ptr("file"), opt_.load_assets);
      countTexture(c.file, o.ptr("file"));
    } else {
      c.kind = ColorDesc::Kind::Checker;
      Obj k(*checker, o.ptr("checker"), "checker");
      k.allow({"scale", "a", "b"});
      c.checker_scale = k.getFloat("scale", c.checker_scale);
      if (!(c.checker_scale > 0.f)) fail(k.ptr("scale"), "checker scale must be > 0, got " + fmt(c.checker_scale));
      if (const json* a = k.find("a")) c.checker_a = readColor(*a, k.ptr("a"), 0.f, 1.f, "reflectance");
      if (const json* b = k.find("b")) c.checker_b = readColor(*b, k.ptr("b"), 0.f, 1.f, "reflectance");
    }
    return c;
  }

  // --- materials -----------------------------------------------------------------------------------

  void parseMaterials(const json& j, const std::string& ptr) {
    if (!j.is_object()) fail(ptr, "expected an object of named materials, got " + typeName(j));
    for (const auto& [name, value] : j.items()) {
      const std::string mptr = at(ptr, name);
      if (name.empty()) fail(mptr, "material names must not be empty");
      MaterialDesc m = parseMaterial(value, mptr);
      m.name = name;
      materialIndex_[name] = static_cast<int>(desc_.materials.size());
      desc_.materials.push_back(std::move(m));
    }
  }

  MaterialDesc parseMaterial(const json& j, const std::string& ptr) {
    Obj o(j, ptr, "material");
    MaterialDesc m;
    if (!j.contains("type"))
      fail(at(ptr, "type"), "missing required field 'type' in material; valid types: " +
                                joinNames({"diffuse", "phong", "mirror", "dielectric", "microfacet"}));
    m.type = readEnum(j["type"], at(ptr, "type"), "material type", kMaterials);
    switch (m.type) {
      case MaterialType::Diffuse:
      case MaterialType::Mirror: o.allow({"type", "albedo", "emission", "two_sided"}); break;
      case MaterialType::Phong: o.allow({"type", "kd", "ks", "shininess", "emission", "two_sided"}); break;
      case MaterialType::Dielectric: o.allow({"type", "ior", "emission", "two_sided"}); break;
      case MaterialType::Microfacet:
        o.allow({"type", "albedo", "roughness", "metallic", "emission", "two_sided"});
        break;
    }
    if (m.type == MaterialType::Diffuse || m.type == MaterialType::Mirror || m.type == MaterialType::Microfacet) {
      if (const json* a = o.find("albedo")) m.albedo = parseColor(*a, o.ptr("albedo"));
    }
    if (m.type == MaterialType::Phong) {
      if (const json* kd = o.find("kd")) m.kd = parseColor(*kd, o.ptr("kd"));
      if (const json* ks = o.find("ks")) m.ks = readColor(*ks, o.ptr("ks"), 0.f, 1.f, "reflectance");
      m.shininess = o.getFloat("shininess", m.shininess);
      if (!(m.shininess >= 0.f)) fail(o.ptr("shininess"), "shininess must be >= 0, got " + fmt(m.shininess));
    }
    if (m.type == MaterialType::Dielectric) {
      m.ior = o.getFloat("ior", m.ior);
      if (!(m.ior > 0.f)) fail(o.ptr("ior"), "ior must be > 0, got " + fmt(m.ior));
    }
    if (m.type == MaterialType::Microfacet) {
      m.roughness = o.getFloat("roughness", m.roughness);
      if (!(m.roughness >= 0.f && m.roughness <= 1.f))
        fail(o.ptr("roughness"), "roughness must be in [0, 1], got " + fmt(m.roughness));
      m.metallic = o.getFloat("metallic", m.metallic);
      if (!(m.metallic >= 0.f && m.metallic <= 1.f))
        fail(o.ptr("metallic"), "metallic must be in [0, 1], got " + fmt(m.metallic));
    }
    if (const json* e = o.find("emission")) m.emission = readColor(*e, o.ptr("emission"), 0.f, FLT_MAX, "emission");
    m.two_sided = o.getBool("two_sided", m.two_sided);
    return m;
  }

  // An imported file's texture: its image (a file inside the scene's folder, or embedded bytes), sampler
  // and uv transform.
  template <class Bad>
  ColorDesc importTexture(const ImportedTexture& t, const std::string& filePtr, const Bad& bad) {
    ColorDesc c;
    c.kind = ColorDesc::Kind::Image;
    // Imported models are usually seen at many scales: trilinear, unless the sampler says nearest.
    c.filter = t.nearest ? TextureFilter::Nearest : TextureFilter::Trilinear;
    c.uv_transform = t.uv_transform;
    auto wrap = [](ImportedTexture::Wrap w) {
      return w == ImportedTexture::Wrap::Clamp ? TextureWrap::Clamp
             : w == ImportedTexture::Wrap::Mirror ? TextureWrap::Mirror : TextureWrap::Repeat;
    };
    c.wrap_u = wrap(t.wrap_u);
    c.wrap_v = wrap(t.wrap_v);
    for (int i = 0; i < 3; ++i)
      for (int j = 0; j < 3; ++j)
        if (!std::isfinite(t.uv_transform[i][j])) bad("texture transform is not finite");
    if (t.image.embedded()) {
      // Bytes inside the model file: bounded like a file of their own, decoded from memory.
      if (t.image.bytes->size() > limits::kMaxAssetBytes)
        fail(filePtr, "embedded image '" + t.image.file.filename().string() + "' is larger than " +
                          std::to_string(limits::kMaxAssetBytes) + " bytes", Kind::TooLarge);
      c.file = t.image.file;
      c.bytes = t.image.bytes;
    } else {
      std::error_code ec;
      const fs::path full = fs::weakly_canonical(t.image.file, ec);
      if (ec || !isInside(root_, full)) bad("texture '" + t.image.file.string() + "' is outside the scene's folder");
      checkAsset(full, filePtr, full.lexically_relative(root_).generic_string());
      c.file = full;
    }
    countTexture(c.file, filePtr);
    return c;
  }

  // A material found in an OBJ/glTF file, checked like a document's own (errors at the file pointer).
  int importMaterial(const ImportedMaterial& im, int index, const std::string& shapePtr, const std::string& filePtr) {
    // Unnamed materials (common in glTF) are named by their index in the file.
    const std::string name = shapePtr + "/" + (im.name.empty() ? "material" + std::to_string(index) : im.name);
    auto bad = [&](const std::string& what) { fail(filePtr, "material '" + im.name + "' in the file: " + what); };
    auto checkColor = [&](const Color& c, float hi, const char* what) {
      for (int i = 0; i < 3; ++i)
        if (!std::isfinite(c[i]) || c[i] < 0.f || c[i] > hi)
          bad(std::string(what) + " component " + fmt(c[i]) +
              (hi > 1.f ? " is negative or not finite" : " is outside [0, 1]"));
    };
    MaterialDesc m;
    m.name = name;
    checkColor(im.base_color, 1.f, "base colour");
    checkColor(im.emission, FLT_MAX, "emission");
    ColorDesc base;
    base.value = im.base_color;
    if (!im.base_color_texture.empty()) {
      base = importTexture(im.base_color_texture, filePtr, bad);
      // glTF: baseColorFactor x texture. MTL: map_Kd replaces Kd, as Blender's importer reads it (its
      // exporter writes Kd 0.8 next to a map_Kd, which a product would darken by a fifth).
      if (im.is_pbr) base.factor = im.base_color;
      base.value = im.base_color;
    }
    if (im.special == ImportedMaterial::Special::Glass) {
      if (!(im.ior > 0.f) || !std::isfinite(im.ior)) bad("Ni " + fmt(im.ior) + " must be > 0");
      m.type = MaterialType::Dielectric;
      m.ior = im.ior;
    } else if (im.special == ImportedMaterial::Special::Mirror) {
      checkColor(im.specular, 1.f, "specular colour");
      m.type = MaterialType::Mirror;
      // The reflectance is Ks; an exporter that wrote illum 3 without Ks means a plain mirror of Kd.
      if (maxComponent(im.specular) > 0.f) base = ColorDesc{ColorDesc::Kind::Constant, im.specular};
      m.albedo = base;
    } else if (im.is_pbr) {
      if (!(im.roughness >= 0.f && im.roughness <= 1.f)) bad("roughness " + fmt(im.roughness) + " is outside [0, 1]");
      if (!(im.metallic >= 0.f && im.metallic <= 1.f)) bad("metallic " + fmt(im.metallic) + " is outside [0, 1]");
      m.type = MaterialType::Microfacet;
      m.albedo = base;
      m.roughness = im.roughness;
      m.metallic = im.metallic;
      if (!im.metallic_roughness_texture.empty()) {
        m.metallic_roughness = importTexture(im.metallic_roughness_texture, filePtr, bad);
        m.metallic_roughness.data = true;  // linear data, not colour
      }
    } else if ((maxComponent(im.specular) > 0.f || !im.specular_texture.empty()) && im.shininess > 0.f) {
      checkColor(im.specular, 1.f, "specular colour");
      if (!std::isfinite(im.shininess)) bad("shininess is not finite");
      m.type = MaterialType::Phong;
      m.kd = base;
      m.ks = im.specular;
      m.shininess = im.shininess;
      if (!im.specular_texture.empty()) m.ks_texture = importTexture(im.specular_texture, filePtr, bad);
    } else {
      m.type = MaterialType::Diffuse;
      m.albedo = base;
    }
    m.emission = im.emission;
    if (!im.emission_texture.empty() && m.isEmissive()) m.emission_texture = importTexture(im.emission_texture, filePtr, bad);
    if (!im.normal_texture.empty() && m.type != MaterialType::Dielectric) {
      if (!std::isfinite(im.normal_scale)) bad("normal map scale is not finite");
      m.normal_map = importTexture(im.normal_texture, filePtr, bad);
      m.normal_map.data = true;  // linear vectors, not colour
      m.normal_scale = im.normal_scale;
    }
    if (im.alpha_mode != ImportedMaterial::Alpha::Opaque) {
      if (!std::isfinite(im.alpha_cutoff)) bad("alpha cutoff is not finite");
      m.alpha_mode = im.alpha_mode == ImportedMaterial::Alpha::Mask ? AlphaMode::Mask : AlphaMode::Blend;
      m.alpha_cutoff = im.alpha_cutoff;
      m.alpha.value = Color(im.alpha);
      if (!im.alpha_texture.empty()) {
        m.alpha = importTexture(im.alpha_texture, filePtr, bad);
        m.alpha.data = true;
        m.alpha.channels = im.alpha_from_grey ? ImageChannels::AlphaOrGrey : ImageChannels::Alpha;
        m.alpha.factor = Color(im.alpha);
        m.alpha.value = Color(im.alpha);
      }
      // Fully covered everywhere (alpha 1, no texture): nothing to test.
      if (!m.alpha.isTexture() && (m.alpha_mode == AlphaMode::Blend ? im.alpha >= 1.f : im.alpha >= im.alpha_cutoff))
        m.alpha_mode = AlphaMode::Opaque;
    }
    desc_.materials.push_back(std::move(m));
    return static_cast<int>(desc_.materials.size()) - 1;
  }

  int lookupMaterial(const json& j, const std::string& ptr) {
    const std::string& name = readString(j, ptr);
    auto it = materialIndex_.find(name);
    if (it == materialIndex_.end()) {
      std::string known;
      for (const auto& [n, i] : materialIndex_) {
        if (known.size() > 200) {
          known += ", ...";
          break;
        }
        known += (known.empty() ? "" : ", ") + n;
      }
      fail(ptr,
           "unknown material '" + name + "'" + (known.empty() ? "; no materials are defined" : "; defined: " + known));
    }
    return it->second;
  }

  // --- geometry helpers ----------------------------------------------------------------------------

  void addTriangles(std::size_t n, const std::string& ptr) {
    if (n > lim_.max_triangles || triangles_ > lim_.max_triangles - n)
      fail(ptr, "the scene would have more than " + std::to_string(lim_.max_triangles) + " triangles", Kind::TooLarge);
    triangles_ += n;
  }

  // A flat list of coordinates, 3 per point, each finite and within the coordinate limit.
  std::vector<Vec3> readPoints(const json& j, const std::string& ptr, const char* what) {
    readArray(j, ptr);
    if (j.size() % 3 != 0)
      fail(ptr, std::string(what) + " has " + std::to_string(j.size()) + " numbers, not a multiple of 3");
    if (j.size() / 3 > UINT32_MAX) fail(ptr, "too many vertices", Kind::TooLarge);
    std::vector<Vec3> out(j.size() / 3);
    for (std::size_t i = 0; i < j.size(); ++i) {
      const json& v = j[i];
      if (!v.is_number()) fail(at(ptr, i), "expected a number, got " + typeName(v));
      const double d = v.get<double>();
      if (!std::isfinite(d)) fail(at(ptr, i), "coordinate is not finite");
      if (std::abs(d) > limits::kMaxCoordinate)
        fail(at(ptr, i), "coordinate " + fmt(d) + " exceeds the limit of " + fmt(limits::kMaxCoordinate));
      out[i / 3][static_cast<int>(i % 3)] = static_cast<float>(d);
    }
    return out;
  }

  DMat4 parseTransform(const json* j, const std::string& ptr) {
    DMat4 m(1.0);
    if (!j) return m;
    readArray(*j, ptr);
    for (std::size_t i = 0; i < j->size(); ++i) {
      const std::string sptr = at(ptr, i);
      Obj o((*j)[i], sptr, "transform step");
      o.allow({"translate", "scale", "rotate", "matrix"});
      if ((*j)[i].size() != 1)
        fail(sptr, "a transform step has exactly one of translate, scale, rotate, matrix (got " +
                       std::to_string((*j)[i].size()) + " fields)");
      if (const json* t = o.find("translate")) {
        const DVec3 v = readDVec3(*t, o.ptr("translate"));
        for (int k = 0; k < 3; ++k)
          if (std::abs(v[k]) > limits::kMaxCoordinate)
            fail(at(o.ptr("translate"), std::size_t(k)), "translation exceeds the coordinate limit");
        m = then(m, translation(v));
      } else if (const json* s = o.find("scale")) {
        const DVec3 v = readDVec3(*s, o.ptr("scale"));
        for (int k = 0; k < 3; ++k)
          if (v[k] == 0.0) fail(at(o.ptr("scale"), std::size_t(k)), "a scale of 0 collapses the shape");
        m = then(m, scaling(v));
      } else if (const json* r = o.find("rotate")) {
        Obj ro(*r, o.ptr("rotate"), "rotation");
        ro.allow({"axis", "degrees"});
        const DVec3 axis = readDVec3(ro.require("axis"), ro.ptr("axis"));
        if (!(glm::length(axis) > 1e-12)) fail(ro.ptr("axis"), "the rotation axis must be a non-zero vector");
        const double deg = readNumber(ro.require("degrees"), ro.ptr("degrees"));
        m = then(m, rotation(axis, deg));
      } else if (const json* mm = o.find("matrix")) {
        const std::string mp = o.ptr("matrix");
        readArray(*mm, mp);
        if (mm->size() != 16) fail(mp, "a matrix has 16 numbers (row-major), got " + std::to_string(mm->size()));
        std::array<double, 16> a{};
        for (std::size_t k = 0; k < 16; ++k) a[k] = readNumber((*mm)[k], at(mp, k));
        const DMat4 step = fromRowMajor(a);
        if (!isAffine(step)) fail(mp, "the last row of the matrix must be [0, 0, 0, 1] (no projective transforms)");
        if (!(std::abs(linearDeterminant(step)) > 1e-300)) fail(mp, "the matrix is singular (it collapses the shape)");
        m = then(m, step);
      }
    }
    const double det = linearDeterminant(m);
    if (!std::isfinite(det) || det == 0.0) fail(ptr, "the composed transform is singular or not finite");
    return m;
  }

  MeshModifiers parseModifiers(const Obj& o) {
    MeshModifiers mods;
    if (o.has("subdivide")) {
      const std::int64_t n = readInteger(o.require("subdivide"), o.ptr("subdivide"));
      if (n < 0) fail(o.ptr("subdivide"), "subdivide must be >= 0, got " + std::to_string(n));
      if (n > limits::kMaxSubdivide)
        fail(o.ptr("subdivide"),
             "subdivide " + std::to_string(n) + " exceeds the limit of " + std::to_string(limits::kMaxSubdivide) +
                 " levels",
             Kind::TooLarge);
      mods.subdivide = static_cast<int>(n);
    }
    if (o.has("simplify")) {
      mods.simplify = readFloat(o.require("simplify"), o.ptr("simplify"));
      mods.simplifyGiven = true;
      if (!(mods.simplify > 0.f && mods.simplify <= 1.f))
        fail(o.ptr("simplify"), "simplify keeps a fraction of the triangles in (0, 1], got " + fmt(mods.simplify));
    }
    return mods;
  }

  // Runs the modifiers in object space (simplify first, so subdivision refines the simplified mesh and
  // the intermediate never exceeds the final size), then the transform; accounts the triangles.
  void finishMesh(TriangleMesh& mesh, const MeshModifiers& mods, const DMat4& m, const Obj& o) {
    try {
      if (mods.simplifyGiven && mods.simplify < 1.f) mesh = simplifyQem(mesh, mods.simplify);
    } catch (const SceneError&) {
      throw;
    } catch (const Error& e) {
      fail(o.ptr("simplify"), std::string("simplification failed: ") + e.what());
    }
    if (mods.subdivide > 0) {
      const std::size_t factor = std::size_t(1) << (2 * mods.subdivide);
      const std::size_t predicted = mesh.triangleCount() * factor;
      if (mesh.triangleCount() > lim_.max_triangles / factor || triangles_ + predicted > lim_.max_triangles)
        fail(o.ptr("subdivide"),
             "subdividing " + std::to_string(mods.subdivide) + " levels would exceed the limit of " +
                 std::to_string(lim_.max_triangles) + " triangles",
             Kind::TooLarge);
      try {
        mesh = loopSubdivide(mesh, mods.subdivide);
      } catch (const SceneError&) {
        throw;
      } catch (const Error& e) {
        fail(o.ptr("subdivide"), std::string("subdivision failed: ") + e.what());
      }
    }
    addTriangles(mesh.triangleCount(), o.ptr());
    transformMesh(mesh, m);
    for (const auto& p : mesh.positions)
      if (!isFinite(p) || maxComponent(glm::abs(p)) > float(limits::kMaxCoordinate))
        fail(o.has("transform") ? o.ptr("transform") : o.ptr(),
             "the transformed shape has coordinates beyond the limit of " + fmt(limits::kMaxCoordinate));
    // An extreme (but invertible) scale can overflow the inverse transpose.
    for (const auto& n : mesh.normals)
      if (!isFinite(n))
        fail(o.has("transform") ? o.ptr("transform") : o.ptr(), "the transform makes the shape's normals non-finite");
  }

  // Checks a mesh coming from a file (the importer already bounds-checked indices).
  void checkImportedMesh(TriangleMesh& mesh, const std::string& filePtr) {
    for (const auto& p : mesh.positions)
      if (!isFinite(p) || maxComponent(glm::abs(p)) > float(limits::kMaxCoordinate))
        fail(filePtr, "the file has a vertex with a non-finite or out-of-range coordinate");
    for (auto& n : mesh.normals) {
      if (!isFinite(n)) fail(filePtr, "the file has a non-finite normal");
      // Files do not promise unit normals. A zero one is kept zero, as in JSON meshes: the triangles
      // using it shade with their geometric normal (docs/scene-format.md).
      n = unitOrZero(n);
    }
    for (const auto& t : mesh.uvs)
      if (!std::isfinite(t.x) || !std::isfinite(t.y)) fail(filePtr, "the file has a non-finite texture coordinate");
    for (auto i : mesh.indices)
      if (i >= mesh.positions.size()) fail(filePtr, "the file has a face index out of range");
    if ((!mesh.normals.empty() && mesh.normals.size() != mesh.positions.size()) ||
        (!mesh.uvs.empty() && mesh.uvs.size() != mesh.positions.size()) ||
        (!mesh.tangents.empty() && mesh.tangents.size() != mesh.positions.size()) ||
        (!mesh.colors.empty() && mesh.colors.size() != mesh.positions.size()))
      fail(filePtr, "the file's normals, tangents, colours or texture coordinates do not match its vertices");
    // A tangent that names no direction makes its triangles take one from their uvs (shading/NormalMap.h).
    for (auto& t : mesh.tangents)
      if (!isFinite(Vec3(t))) t = Vec4(0.f, 0.f, 0.f, t.w < 0.f ? -1.f : 1.f);
  }

  // --- shapes --------------------------------------------------------------------------------------

  void parseShapes(const json& j, const std::string& ptr) {
    readArray(j, ptr);
    if (j.size() > static_cast<std::size_t>(limits::kMaxShapes))
      fail(ptr, std::to_string(j.size()) + " shapes exceed the limit of " + std::to_string(limits::kMaxShapes),
           Kind::TooLarge);
    for (std::size_t i = 0; i < j.size(); ++i) parseShape(j[i], at(ptr, i));
    if (desc_.shapes.size() > static_cast<std::size_t>(limits::kMaxShapes))
      fail(ptr, "the imported files make more than " + std::to_string(limits::kMaxShapes) + " shapes", Kind::TooLarge);
  }

  void parseShape(const json& j, const std::string& ptr) {
    Obj o(j, ptr, "shape");
    static const std::string kTypes = "mesh, sphere, obj, gltf, curve";
    if (!j.contains("type")) fail(at(ptr, "type"), "missing required field 'type' in shape; valid types: " + kTypes);
    const std::string& type = readString(j["type"], at(ptr, "type"));
    if (type == "mesh") {
      o.allow({"type", "positions", "indices", "normals", "uvs", "material", "transform", "subdivide", "simplify"});
      parseMesh(o);
    } else if (type == "sphere") {
      o.allow({"type", "center", "radius", "material", "transform"});
      parseSphere(o);
    } else if (type == "obj" || type == "gltf") {
      o.allow({"type", "file", "material", "transform", "subdivide", "simplify"});
      parseImported(o, type == "gltf");
    } else if (type == "curve") {
      o.allow({"type", "control_points", "width", "segments", "sides", "material", "transform"});
      parseCurve(o);
    } else {
      fail(at(ptr, "type"), "unknown shape type '" + type + "'; valid: " + kTypes);
    }
  }

  void parseMesh(const Obj& o) {
    ShapeDesc s;
    s.type = ShapeType::Mesh;
    s.pointer = o.ptr();
    s.material = lookupMaterial(o.require("material"), o.ptr("material"));
    TriangleMesh& mesh = s.mesh;
    mesh.positions = readPoints(o.require("positions"), o.ptr("positions"), "positions");
    const std::size_t nv = mesh.positions.size();

    const json& idx = readArray(o.require("indices"), o.ptr("indices"));
    const std::string iptr = o.ptr("indices");
    if (idx.size() % 3 != 0) fail(iptr, "indices has " + std::to_string(idx.size()) + " entries, not a multiple of 3");
    if (idx.empty()) fail(iptr, "a mesh needs at least one triangle");
    if (idx.size() / 3 > lim_.max_triangles || triangles_ + idx.size() / 3 > lim_.max_triangles)
      fail(iptr, "the scene would have more than " + std::to_string(lim_.max_triangles) + " triangles", Kind::TooLarge);
    mesh.indices.resize(idx.size());
    for (std::size_t i = 0; i < idx.size(); ++i) {
      const std::int64_t k = readInteger(idx[i], at(iptr, i));
      if (k < 0 || static_cast<std::uint64_t>(k) >= nv)
        fail(at(iptr, i),
             "index " + std::to_string(k) + " is out of range: the mesh has " + std::to_string(nv) + " vertices");
      mesh.indices[i] = static_cast<std::uint32_t>(k);
    }

    if (const json* n = o.find("normals")) {
      mesh.normals = readPoints(*n, o.ptr("normals"), "normals");
      if (mesh.normals.size() != nv)
        fail(o.ptr("normals"), "normals has " + std::to_string(n->size()) + " numbers; expected 3 per vertex (" +
                                   std::to_string(3 * nv) + ")");
      // A zero-length normal is accepted and kept zero: it names no direction, so every mode shades the
      // triangles using it with their geometric normal (docs/scene-format.md). The others are renormalized.
      for (Vec3& nrm : mesh.normals) nrm = unitOrZero(nrm);
    }
    if (const json* t = o.find("uvs")) {
      const std::string tptr = o.ptr("uvs");
      readArray(*t, tptr);
      if (t->size() != 2 * nv)
        fail(tptr, "uvs has " + std::to_string(t->size()) + " numbers; expected 2 per vertex (" +
                       std::to_string(2 * nv) + ")");
      mesh.uvs.resize(nv);
      for (std::size_t i = 0; i < t->size(); ++i) {
        const float v = readFloat((*t)[i], at(tptr, i));
        mesh.uvs[i / 2][static_cast<int>(i % 2)] = v;
      }
    }
    const MeshModifiers mods = parseModifiers(o);
    const DMat4 m = parseTransform(o.find("transform"), o.ptr("transform"));
    finishMesh(mesh, mods, m, o);
    desc_.shapes.push_back(std::move(s));
  }

  void parseSphere(const Obj& o) {
    ShapeDesc s;
    s.type = ShapeType::Sphere;
    s.pointer = o.ptr();
    s.material = lookupMaterial(o.require("material"), o.ptr("material"));
    s.center = readVec3(o.require("center"), o.ptr("center"));
    s.radius = readFloat(o.require("radius"), o.ptr("radius"));
    // Zero is accepted (a point: skipped at build and counted in degenerate_primitives); negative is not.
    if (!(s.radius >= 0.f)) fail(o.ptr("radius"), "radius must be >= 0, got " + fmt(s.radius));
    if (s.radius > float(limits::kMaxCoordinate)) fail(o.ptr("radius"), "radius exceeds the coordinate limit");
    if (o.has("transform")) {
      const DMat4 m = parseTransform(o.find("transform"), o.ptr("transform"));
      // Spheres stay exact (not tessellated), so only similarity transforms are representable.
      const auto scale = uniformScaleFactor(m);
      if (!scale)
        fail(o.ptr("transform"),
             "a sphere's transform must scale uniformly (a non-uniform scale or shear would make "
             "an ellipsoid; use a mesh for that)");
      s.center = transformPoint(m, s.center);
      s.radius = static_cast<float>(double(s.radius) * *scale);
      if (!isFinite(s.center) || maxComponent(glm::abs(s.center)) > float(limits::kMaxCoordinate) ||
          !std::isfinite(s.radius) || !(s.radius >= 0.f) || s.radius > float(limits::kMaxCoordinate))
        fail(o.ptr("transform"), "the transformed sphere is beyond the coordinate limit");
    }
    desc_.shapes.push_back(std::move(s));
  }

  void parseImported(const Obj& o, bool gltf) {
    const std::string filePtr = o.ptr("file");
    const fs::path file = resolveFile(o.require("file"), filePtr, opt_.load_assets);
    // OBJ: "material" is required as the fallback for faces without usemtl; glTF: optional.
    int fallback = -1;
    if (const json* mat = gltf ? o.find("material") : &o.require("material"))
      fallback = lookupMaterial(*mat, o.ptr("material"));
    const MeshModifiers mods = parseModifiers(o);
    const DMat4 m = parseTransform(o.find("transform"), o.ptr("transform"));
    if (!opt_.load_assets) return;

    ImportedScene imported;
    try {
      imported = gltf ? importGltf(file) : importObj(file);
    } catch (const SceneError&) {
      throw;
    } catch (const std::exception& e) {
      // The importers report bad files as Error, but third-party loaders may also throw std exceptions
      // (length_error, bad_alloc on absurd counts); either way the file is at fault.
      fail(filePtr, std::string("cannot import: ") + e.what());
    }
    for (std::string& w : imported.warnings) desc_.warnings.push_back({filePtr, std::move(w)});
    std::map<int, int> materialMap;  // imported index -> scene index, appended on first use
    std::size_t added = 0;
    for (auto& im : imported.meshes) {
      if (im.mesh.triangleCount() == 0) continue;
      checkImportedMesh(im.mesh, filePtr);
      ShapeDesc s;
      s.type = ShapeType::Mesh;
      s.pointer = o.ptr();
      if (im.material >= 0 && im.material < static_cast<int>(imported.materials.size())) {
        auto it = materialMap.find(im.material);
        if (it == materialMap.end())
          it = materialMap
                   .emplace(im.material,
                            importMaterial(imported.materials[std::size_t(im.material)], im.material, o.ptr(), filePtr))
                   .first;
        s.material = it->second;
      } else {
        if (fallback < 0)
          fail(o.ptr("material"), "the file has meshes without a material, so the shape needs a fallback 'material'");
        s.material = fallback;
      }
      s.mesh = std::move(im.mesh);
      finishMesh(s.mesh, mods, m, o);
      desc_.shapes.push_back(std::move(s));
      ++added;
    }
    addImportedLights(imported.lights, m, filePtr);
    if (!imported.cameras.empty()) {
      for (ImportedCamera& c : imported.cameras) {
        // The shape's transform moves the camera with the model; its scale scales the projection's
        // distances (near, far, the orthographic height), as the node's own scale does.
        const glm::dmat3 linear(m);
        c.position = glm::dvec3(m * glm::dvec4(c.position, 1.0));
        const glm::dvec3 f = linear * c.forward, u = linear * c.up;
        c.scale *= glm::length(f);
        c.forward = glm::normalize(f);
        c.up = glm::normalize(u);
      }
      gltfCameras_[o.ptr()] = std::move(imported.cameras);
    }
    if (added == 0 && imported.lights.empty() && !gltfCameras_.count(o.ptr()))
      fail(filePtr, "the file contains no triangles");
  }

  // KHR_lights_punctual lights of a glTF shape, in its file's world space, to scene lights: moved by the
  // shape's transform, and from photometric to Lucent's radiometric units by the candela's definition
  // (683 lm/W): I [W/sr] = colour x intensity [cd] / 683, E [W/m^2] = colour x intensity [lux] / 683 (so
  // Blender's exporter, which writes P/(4 pi) x 683 cd for a P-watt point light, round-trips to P/(4 pi)
  // W/sr). `range` is not honoured: said in a warning.
  void addImportedLights(const std::vector<ImportedLight>& lights, const DMat4& m, const std::string& filePtr) {
    if (desc_.lights.size() + lights.size() > static_cast<std::size_t>(limits::kMaxLights))
      fail(filePtr, "the file's lights exceed the limit of " + std::to_string(limits::kMaxLights) + " lights",
           Kind::TooLarge);
    constexpr float kLumensPerWatt = 683.f;
    const glm::dmat3 linear(m);
    for (const ImportedLight& il : lights) {
      LightDesc l;
      const DVec3 p = DVec3(m * glm::dvec4(il.position, 1.0));
      const DVec3 d = linear * il.direction;
      if (!isFinite(Vec3(p)) || maxComponent(glm::abs(p)) > limits::kMaxCoordinate)
        fail(filePtr, il.who + ": the light's position is beyond the coordinate limit");
      if (!(glm::length(d) > 0.0) || !std::isfinite(glm::length(d)))
        fail(filePtr, il.who + ": the shape's transform collapses the light's direction");
      l.position = Vec3(p);
      l.direction = Vec3(glm::normalize(d));
      const Color value = il.intensity / kLumensPerWatt;
      if (!isFinite(value)) fail(filePtr, il.who + "/intensity: does not fit a float");
      switch (il.type) {
        case ImportedLight::Type::Point:
          l.type = LightType::Point;
          l.intensity = value;
          break;
        case ImportedLight::Type::Spot:
          l.type = LightType::Spot;
          l.intensity = value;
          l.inner_angle = float(il.inner_cone);
          l.outer_angle = std::min(float(il.outer_cone), float(glm::radians(90.0)));
          break;
        case ImportedLight::Type::Directional:
          l.type = LightType::Directional;
          l.irradiance = value;
          break;
      }
      if (il.range > 0.0 && il.type != ImportedLight::Type::Directional)
        desc_.warnings.push_back({filePtr, il.who + "/range: " + fmt(float(il.range)) +
                                               " ignored (Lucent's lights fall off as 1/d^2 with no cutoff)"});
      desc_.lights.push_back(l);
    }
  }

  // `"camera": {"type": "gltf", "shape": I, "camera": N}`: camera N of the glTF file of /shapes/I, as the
  // first node of its default scene that uses it places it (and the shape's transform moves it).
  void resolveGltfCamera(const json* shapes) {
    for (const auto& [shapePtr, cams] : gltfCameras_) {
      const bool used = gltfCamera_.given && shapePtr == "/shapes/" + std::to_string(gltfCamera_.shape);
      if (!used || cams.size() > 1)
        desc_.warnings.push_back({shapePtr + "/file", "/cameras: " + std::to_string(cams.size() - (used ? 1 : 0)) +
                                                          " camera(s) ignored (the document's camera is used; "
                                                          "{\"type\": \"gltf\", \"shape\": I, \"camera\": N} "
                                                          "selects one)"});
    }
    if (!gltfCamera_.given) return;
    const std::string& ptr = gltfCamera_.ptr;
    const std::string shapePtr = at(ptr, "shape"), camPtr = at(ptr, "camera");
    const std::int64_t si = gltfCamera_.shape;
    if (!shapes || !shapes->is_array() || si < 0 || static_cast<std::size_t>(si) >= shapes->size())
      fail(shapePtr, "shape " + std::to_string(si) + " does not exist (the scene has " +
                         std::to_string(shapes && shapes->is_array() ? shapes->size() : 0) + " shapes)");
    const json& sj = (*shapes)[static_cast<std::size_t>(si)];
    if (!(sj.is_object() && sj.contains("type") && sj["type"] == "gltf"))
      fail(shapePtr, "shape " + std::to_string(si) + " is not a gltf shape");
    if (!opt_.load_assets) return;  // the file is read where the assets are (the worker)
    const auto it = gltfCameras_.find("/shapes/" + std::to_string(si));
    const ImportedCamera* cam = nullptr;
    if (it != gltfCameras_.end())
      for (const ImportedCamera& c : it->second)
        if (c.index == gltfCamera_.camera) cam = &c;
    if (!cam) {
      std::string placed;
      if (it != gltfCameras_.end())
        for (const ImportedCamera& c : it->second) placed += (placed.empty() ? "" : ", ") + std::to_string(c.index);
      fail(camPtr, "the glTF file of /shapes/" + std::to_string(si) + " places no camera " +
                       std::to_string(gltfCamera_.camera) + " in its default scene (cameras placed by its nodes: " +
                       (placed.empty() ? "none" : placed) + ")");
    }
    CameraDesc c;  // Lucent's defaults for whatever the file leaves open
    const double filmAspect = double(desc_.film.width) / double(desc_.film.height);
    auto warn = [&](const std::string& what) { desc_.warnings.push_back({camPtr, cam->who + what}); };
    if (cam->orthographic) {
      c.type = CameraType::Orthographic;
      if (!(cam->ymag > 0.0) || !(cam->xmag > 0.0) || !std::isfinite(cam->xmag + cam->ymag))
        fail(camPtr, cam->who + ": xmag and ymag must be > 0, got " + fmt(float(cam->xmag)) + ", " + fmt(float(cam->ymag)));
      c.height = float(2.0 * cam->ymag * cam->scale);
      if (std::abs(cam->xmag / cam->ymag / filmAspect - 1.0) > 1e-3)
        warn("/orthographic: xmag / ymag = " + fmt(float(cam->xmag / cam->ymag)) + " differs from the film's aspect " +
             fmt(float(filmAspect)) + "; the film's is used with the height 2 ymag");
    } else {
      c.type = CameraType::Perspective;
      const double deg = glm::degrees(cam->yfov);
      if (!(deg > 0.0 && deg < 180.0))
        fail(camPtr, cam->who + "/perspective/yfov: must be in (0, pi) radians, got " + fmt(float(cam->yfov)));
      c.fov_y = float(deg);
      if (cam->aspect > 0.0 && std::abs(cam->aspect / filmAspect - 1.0) > 1e-3)
        warn("/perspective/aspectRatio: " + fmt(float(cam->aspect)) + " differs from the film's aspect " +
             fmt(float(filmAspect)) + "; the film's is used with the vertical field of view yfov");
    }
    if (cam->znear > 0.0) {
      c.near = float(cam->znear * cam->scale);
      c.near_given = true;
    } else if (!cam->orthographic) {
      fail(camPtr, cam->who + "/perspective/znear: must be > 0, got " + fmt(float(cam->znear)));
    }
    if (cam->zfar > 0.0) {
      c.far = float(cam->zfar * cam->scale);
      c.far_given = true;
      if (!(c.far > (c.near_given ? c.near : 0.f)))
        fail(camPtr, cam->who + ": zfar (" + fmt(float(cam->zfar)) + ") must be greater than znear (" +
                         fmt(float(cam->znear)) + ")");
    }
    if (!(c.near > 0.f) || !std::isfinite(c.near) || !(c.far > c.near) || !std::isfinite(c.far) ||
        !std::isfinite(c.height) || !(c.height > 0.f))
      fail(camPtr, cam->who + ": its near/far/height do not fit a float after the transforms");
    c.position = Vec3(cam->position);
    c.look_at = Vec3(cam->position + cam->forward);
    c.up = Vec3(cam->up);
    if (!isFinite(c.position) || maxComponent(glm::abs(DVec3(c.position))) > limits::kMaxCoordinate)
      fail(camPtr, cam->who + ": the camera's position is beyond the coordinate limit");
    if (glm::length(glm::cross(cam->forward, cam->up)) < 1e-6 || glm::length(DVec3(c.look_at) - DVec3(c.position)) <= 0.0)
      fail(camPtr, cam->who + ": its node transform makes the view and up directions parallel (or the view "
                              "direction vanishes at this position's precision)");
    desc_.camera = c;
  }

  void parseCurve(const Obj& o) {
    ShapeDesc s;
    s.type = ShapeType::Mesh;
    s.pointer = o.ptr();
    s.material = lookupMaterial(o.require("material"), o.ptr("material"));
    const std::vector<Vec3> cps = readPoints(o.require("control_points"), o.ptr("control_points"), "control_points");
    if (cps.size() < 2) fail(o.ptr("control_points"), "a curve needs at least 2 control points");
    if (cps.size() > 64) fail(o.ptr("control_points"), "a curve has at most 64 control points (one Bezier segment)");
    const float width = readFloat(o.require("width"), o.ptr("width"));
    if (!(width > 0.f)) fail(o.ptr("width"), "width must be > 0, got " + fmt(width));
    const int segments = boundedInt(o, "segments", 32, 1, 100000, true);
    const int sides = boundedInt(o, "sides", 8, 3, 256, true);
    const DMat4 m = parseTransform(o.find("transform"), o.ptr("transform"));
    // Check the budget before building: 2 triangles per quad of the tube.
    const std::size_t predicted = std::size_t(segments) * std::size_t(sides) * 2;
    if (triangles_ + predicted > lim_.max_triangles)
      fail(o.ptr("segments"),
           "the curve would exceed the limit of " + std::to_string(lim_.max_triangles) + " triangles", Kind::TooLarge);
    try {
      s.mesh = curveToMesh(cps, width, segments, sides);
    } catch (const SceneError&) {
      throw;
    } catch (const Error& e) {
      fail(o.ptr(), std::string("cannot build the curve: ") + e.what());
    }
    finishMesh(s.mesh, MeshModifiers{}, m, o);
    desc_.shapes.push_back(std::move(s));
  }

  // --- lights --------------------------------------------------------------------------------------

  static Vec3 readDirection(const json& j, const std::string& ptr) {
    const Vec3 d = readVec3(j, ptr);
    if (!(glm::length(DVec3(d)) > 1e-12)) fail(ptr, "direction must be a non-zero vector");
    return Vec3(glm::normalize(DVec3(d)));
  }

  void parseLights(const json& j, const std::string& ptr) {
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

 private:
  struct GltfCameraRef {
    bool given = false;
    std::int64_t shape = -1, camera = 0;
    std::string ptr;
  };
  GltfCameraRef gltfCamera_;
  std::map<std::string, std::vector<ImportedCamera>> gltfCameras_;  // gltf shape pointer -> its cameras
  const ParseOptions& opt_;
  const ParseLimits& lim_;
  fs::path root_;
  SceneDesc desc_;
  std::map<std::string, int> materialIndex_;
  std::set<std::string> textureFiles_;
  std::size_t triangles_ = 0;
};

json parseJson(std::string_view text, const ParseLimits& limits) {
  if (text.size() > limits.max_bytes)
    fail("",
         "the scene document has " + std::to_string(text.size()) + " bytes; the limit is " +
             std::to_string(limits.max_bytes),
         Kind::TooLarge);
  PointerTracker track;
  const int maxDepth = limits.max_depth_json;
  auto callback = [&](int depth, json::parse_event_t event, json& parsed) -> bool {
    switch (event) {
      case json::parse_event_t::object_start:
      case json::parse_event_t::array_start:
        // `depth` is the nesting level outside this container; refuse before the DOM grows deeper.
        if (depth >= maxDepth)
          fail(track.pointer(), "the document nests deeper than " + std::to_string(maxDepth) + " levels",
               Kind::Malformed);
        track.frames.push_back({event == json::parse_event_t::array_start, 0, {}, {}});
        break;
      case json::parse_event_t::key:
        if (!track.frames.empty() && parsed.is_string()) {
          auto& frame = track.frames.back();
          frame.key = parsed.get<std::string>();
          // JSON leaves duplicate names undefined and nlohmann keeps the last one silently, which would let
          // {"spp": 4, "spp": 1e9} mean different things to different readers.
          if (!frame.keys.insert(frame.key).second)
            fail(track.pointer(), "duplicate field '" + frame.key + "'", Kind::Invalid);
        }
        break;
      case json::parse_event_t::value: track.completed(); break;
      case json::parse_event_t::object_end:
      case json::parse_event_t::array_end:
        if (!track.frames.empty()) track.frames.pop_back();
        track.completed();
        break;
    }
    return true;
  };
  try {
    return json::parse(text.begin(), text.end(), callback, /*allow_exceptions=*/true, /*ignore_comments=*/false);
  } catch (const json::parse_error& e) {
    fail("", "malformed JSON at byte " + std::to_string(e.byte) + ": " + e.what(), Kind::Malformed);
  } catch (const json::out_of_range& e) {
    // Number overflow (1e400) is found by the lexer: report it like any other non-finite value.
    fail(track.pointer(), std::string("number out of range: ") + e.what(), Kind::Invalid);
  } catch (const json::exception& e) {
    fail("", std::string("malformed JSON: ") + e.what(), Kind::Malformed);
  }
}

}  // namespace

SceneDesc parseScene(std::string_view text, const ParseOptions& options) {
  const json doc = parseJson(text, options.limits);
  return Parser(options).parse(doc);
}

SceneDesc loadSceneFile(const std::filesystem::path& file, const ParseLimits& limits) {
  std::error_code ec;
  if (!fs::is_regular_file(file, ec)) fail("", "cannot open scene file '" + file.string() + "'");
  const auto size = fs::file_size(file, ec);
  if (ec) fail("", "cannot read scene file '" + file.string() + "': " + ec.message());
  if (size > limits.max_bytes)
    fail("", "the scene file has " + std::to_string(size) + " bytes; the limit is " + std::to_string(limits.max_bytes),
         Kind::TooLarge);
  std::ifstream in(file, std::ios::binary);
  if (!in) fail("", "cannot open scene file '" + file.string() + "'");
  std::string text(static_cast<std::size_t>(size), '\0');
  in.read(text.data(), static_cast<std::streamsize>(size));
  text.resize(static_cast<std::size_t>(in.gcount()));
  ParseOptions options;
  options.limits = limits;
  options.base_dir = fs::absolute(file, ec).parent_path();
  return parseScene(text, options);
}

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
  j["cull_backfaces"] = r.cull_backfaces;
  j["shadow_map_size"] = r.shadow_map_size;
  j["plan"] = planModeName(r.plan);
  return j.dump();
}

}  // namespace lucent
