#include "server/http/OpenApi.h"

#include <cfloat>
#include <nlohmann/json.hpp>
#include <set>
#include <stdexcept>

#include "renderer/core/Limits.h"
#include "server/http/Routes.h"

namespace lucent::server {
using nlohmann::json;

namespace {

std::string lower(std::string_view s) {
  std::string out(s);
  for (char& c : out) c = static_cast<char>(c >= 'A' && c <= 'Z' ? c - 'A' + 'a' : c);
  return out;
}

// "/v1/jobs/{id}/image" -> "preflight_v1_jobs_id_image"
std::string preflightId(const std::string& path) {
  std::string id = "preflight";
  bool sep = true;
  for (char c : path) {
    const bool word = (c >= 'a' && c <= 'z') || (c >= 'A' && c <= 'Z') || (c >= '0' && c <= '9');
    if (!word) {
      sep = true;
      continue;
    }
    if (sep) id += '_';
    sep = false;
    id += c;
  }
  return id == "preflight" ? "preflight_root" : id;
}

// Puts this server's limits into the schemas: the document describes what this server accepts.
void applyLimits(json& doc, const OpenApiLimits& lim) {
  json& s = doc["components"]["schemas"];
  auto set = [&](const char* pointer, const json& value) {
    const json::json_pointer p(pointer);
    // Patching a value that is not in the source is a mismatch between this code and the document.
    if (!s.contains(p.parent_pointer())) throw std::logic_error(std::string("openapi: no schema at ") + pointer);
    s[p] = value;
  };
  const double coord = limits::kMaxCoordinate;
  set("/Film/properties/width/maximum", lim.parse.max_dimension);
  set("/Film/properties/height/maximum", lim.parse.max_dimension);
  set("/RenderSettings/properties/spp/maximum", lim.parse.max_spp);
  set("/RenderSettings/properties/max_depth/maximum", limits::kMaxDepth);
  set("/RenderSettings/properties/rr_depth/maximum", limits::kMaxDepth);
  set("/RenderSettings/properties/seconds/maximum", limits::kMaxSeconds);
  set("/RenderSettings/properties/shadow_map_size/maximum", limits::kMaxTextureDimension);
  set("/Subdivide/maximum", limits::kMaxSubdivide);
  set("/Shapes/maxItems", limits::kMaxShapes);
  set("/Lights/maxItems", limits::kMaxLights);
  for (const char* v : {"/Vec3/items", "/FlatPoints/items"}) {
    set((std::string(v) + "/minimum").c_str(), -coord);
    set((std::string(v) + "/maximum").c_str(), coord);
  }
  set("/SphereShape/properties/radius/maximum", coord);
  set("/RgbNonNegative/items/maximum", static_cast<double>(FLT_MAX));
  // What JSON Schema cannot say, stated as numbers (docs/scene-format.md, "Limits").
  doc["info"]["x-lucent-limits"] = {
      {"max_body_bytes", lim.max_body},         {"max_scene_bytes", std::min(lim.max_body, lim.parse.max_bytes)},
      {"max_film_dimension", lim.parse.max_dimension}, {"max_pixels", lim.parse.max_pixels},
      {"max_spp", lim.parse.max_spp},           {"max_triangles", lim.parse.max_triangles},
      {"max_json_depth", lim.parse.max_depth_json},    {"max_texture_files", limits::kMaxTextures},
      {"max_asset_bytes", limits::kMaxAssetBytes}};
}

}  // namespace

std::string openApiDocument(const std::vector<RouteSpec>& routes, const OpenApiLimits& limits) {
  json doc = json::parse(openApiSource());
  const json operations = doc.at("x-operations");
  doc.erase("x-operations");
  std::set<std::string> used;
  json paths = json::object();
  for (const RouteSpec& r : routes) {
    const std::string name(r.operation), path(r.path), method = lower(r.method);
    const std::string where = std::string(r.method) + " " + path;
    if (!operations.contains(name))
      throw std::logic_error("openapi: route " + where + " has no operation '" + name + "' in lucentd.openapi.json");
    if (!used.insert(name).second) throw std::logic_error("openapi: operation '" + name + "' is used twice");
    json op = operations.at(name);
    op["operationId"] = name;
    json& responses = op["responses"];
    // Checked before anything else (Routes::precheck), whatever the route.
    responses["431"] = {{"$ref", "#/components/responses/HeadersTooLarge"}};
    if (r.auth) responses["401"] = {{"$ref", "#/components/responses/Unauthorized"}};
    else op["security"] = json::array();  // answered without the token even with --token-file
    json& item = paths[path];
    if (path.find("{id}") != std::string::npos) {
      item["parameters"] = json::array({{{"$ref", "#/components/parameters/JobId"}}});
      if (!responses.contains("404")) responses["404"] = {{"$ref", "#/components/responses/NotFound"}};
    }
    if (path.find("{sha256}") != std::string::npos)
      item["parameters"] = json::array({{{"$ref", "#/components/parameters/BlobDigest"}}});
    if (item.contains(method)) throw std::logic_error("openapi: " + where + " is routed twice");
    item[method] = std::move(op);
  }
  for (const auto& [name, op] : operations.items())
    if (!used.count(name)) throw std::logic_error("openapi: operation '" + name + "' has no route");
  // Every path of the table answers a CORS preflight (Routes::dispatch).
  for (auto& [path, item] : paths.items()) {
    item["options"] = {
        {"operationId", preflightId(path)},
        {"tags", json::array({"service"})},
        {"summary", "CORS preflight"},
        {"description", "Answered without the token. With an allowed Origin (--cors-origin) the "
                        "Access-Control-Allow-* headers are set; otherwise none are."},
        {"security", json::array()},
        {"responses",
         {{"204",
           {{"description", "No content."},
            {"headers",
             {{"Access-Control-Allow-Origin",
               {{"description", "The configured origin, for an allowed Origin only."}, {"schema", {{"type", "string"}}}}},
              {"Access-Control-Allow-Methods",
               {{"description", "For an allowed Origin only."}, {"schema", {{"type", "string"}}}}}}}}},
          {"431", {{"$ref", "#/components/responses/HeadersTooLarge"}}}}}};
  }
  doc["paths"] = std::move(paths);
  applyLimits(doc, limits);
  return doc.dump(1, ' ', false, json::error_handler_t::strict);
}

}  // namespace lucent::server
