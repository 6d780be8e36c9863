// The OpenAPI document against what it describes: the route table (paths generated from it), the scene
// parser's field and name tables (probed through the parser's own "valid fields" errors, so a field
// added to the parser without the schema, or the other way round, fails here), the limits, and a live
// lucentd (every documented route answers with a documented status; nothing else answers).
#include <catch2/catch.hpp>

#include <httplib.h>

#include <algorithm>
#include <nlohmann/json.hpp>
#include <set>
#include <sstream>
#include <string>

#include "renderer/core/Error.h"
#include "renderer/core/Limits.h"
#include "renderer/scene/SceneParser.h"
#include "server/http/OpenApi.h"
#include "server/http/Routes.h"
#include "tests/server/ServerFixture.h"

using nlohmann::json;
using namespace lucent;
using namespace lucent::server;

namespace {

json document(const OpenApiLimits& limits = {}) { return json::parse(openApiDocument(Routes::table(), limits)); }

const json& schema(const json& doc, const std::string& name) {
  INFO("schema " << name);
  REQUIRE(doc["components"]["schemas"].contains(name));
  return doc["components"]["schemas"][name];
}

std::set<std::string> propertyNames(const json& s) {
  std::set<std::string> out;
  for (const auto& [k, v] : s.at("properties").items()) out.insert(k);
  return out;
}

std::set<std::string> splitNames(const std::string& list) {
  std::set<std::string> out;
  std::stringstream ss(list);
  for (std::string item; std::getline(ss, item, ',');) {
    item.erase(0, item.find_first_not_of(' '));
    out.insert(item);
  }
  return out;
}

// A valid scene with one of everything, the base every probe modifies.
json fullScene() {
  return json::parse(R"({
    "film": {"width": 8, "height": 8},
    "camera": {"type": "perspective", "position": [0, 0, 3], "look_at": [0, 0, 0], "up": [0, 1, 0]},
    "render": {"spp": 1},
    "materials": {"d": {"type": "diffuse"}, "m": {"type": "mirror"}, "p": {"type": "phong"},
                  "g": {"type": "dielectric"}, "f": {"type": "microfacet"},
                  "t": {"type": "diffuse", "albedo": {"checker": {"scale": 2}}}},
    "shapes": [{"type": "mesh", "positions": [0, 0, 0, 1, 0, 0, 0, 1, 0], "indices": [0, 1, 2], "material": "d",
                "transform": [{"rotate": {"axis": [0, 1, 0], "degrees": 10}}]},
               {"type": "sphere", "center": [0, 0, 0], "radius": 1, "material": "d"},
               {"type": "obj", "file": "x.obj", "material": "d"},
               {"type": "gltf", "file": "x.gltf"},
               {"type": "curve", "control_points": [0, 0, 0, 1, 1, 0], "width": 0.1, "material": "d"}],
    "lights": [{"type": "point", "position": [0, 2, 0], "intensity": [1, 1, 1]},
               {"type": "directional", "direction": [0, -1, 0], "irradiance": [1, 1, 1]},
               {"type": "environment", "radiance": [0.1, 0.1, 0.1]},
               {"type": "spot", "position": [0, 2, 0], "direction": [0, -1, 0], "intensity": [1, 1, 1]}]
  })");
}

// Parses `doc` and returns the error's message (the document must be invalid).
std::string parseError(const json& doc) {
  ParseOptions options;
  options.load_assets = false;
  options.base_dir = std::filesystem::temp_directory_path();
  try {
    parseScene(doc.dump(), options);
  } catch (const SceneError& e) {
    return e.what();
  }
  FAIL("the document parsed: " << doc.dump());
  return {};
}

// The names after `marker` in an error message, up to the end.
std::set<std::string> namesAfter(const std::string& message, const std::string& marker) {
  const auto at = message.find(marker);
  INFO(message);
  REQUIRE(at != std::string::npos);
  return splitNames(message.substr(at + marker.size()));
}

std::set<std::string> constsOf(const json& doc, const json& oneOf) {
  std::set<std::string> out;
  for (const auto& ref : oneOf) {
    const std::string name = ref.at("$ref").get<std::string>().substr(std::string("#/components/schemas/").size());
    out.insert(schema(doc, name)["properties"]["type"]["const"].get<std::string>());
  }
  return out;
}

std::set<std::string> enumOf(const json& s) {
  std::set<std::string> out;
  for (const auto& v : s.at("enum")) out.insert(v.get<std::string>());
  return out;
}

}  // namespace

TEST_CASE("openapi: paths are the route table, each operation once, with its security", "[openapi]") {
  const json doc = document();
  CHECK(doc["openapi"] == "3.1.0");
  std::size_t operations = 0;
  for (const auto& [path, item] : doc["paths"].items())
    for (const auto& [method, op] : item.items())
      if (method != "parameters" && method != "options") ++operations;
  CHECK(operations == Routes::table().size());
  for (const RouteSpec& r : Routes::table()) {
    std::string method(r.method);
    std::transform(method.begin(), method.end(), method.begin(), ::tolower);
    INFO(r.method << " " << r.path);
    const json& op = doc["paths"][std::string(r.path)][method];
    CHECK(op["operationId"] == std::string(r.operation));
    // No token needed: an empty security list; otherwise the document-wide bearer schemes and a 401.
    CHECK(op.contains("security") == !r.auth);
    CHECK(op["responses"].contains("401") == r.auth);
    CHECK(doc["paths"][std::string(r.path)].contains("options"));
  }
  // The routes the issue asks for are there.
  for (const char* p : {"/v1/openapi.json", "/v1/jobs", "/v1/jobs/{id}/scene", "/v1/jobs/{id}/thumbnail"})
    CHECK(doc["paths"].contains(p));
  const json& list = doc["paths"]["/v1/jobs"]["get"];
  std::set<std::string> params;
  for (const auto& p : list["parameters"]) params.insert(p["$ref"].get<std::string>());
  CHECK(params == std::set<std::string>{"#/components/parameters/Limit", "#/components/parameters/Before"});
  CHECK(doc["components"]["securitySchemes"]["bearerAuth"]["scheme"] == "bearer");
  const json& events = doc["paths"]["/v1/jobs/{id}/events"]["get"]["responses"]["200"]["content"]["text/event-stream"];
  std::set<std::string> types;
  for (const auto& [k, v] : events["x-sse-events"].items()) types.insert(k);
  CHECK(types == std::set<std::string>{"progress", "image", "done", "failed", "cancelled"});
}

TEST_CASE("openapi: a route table and operations that disagree are refused", "[openapi]") {
  std::vector<RouteSpec> routes = Routes::table();
  routes.push_back({"GET", "/v1/nowhere", "noSuchOperation", true});
  CHECK_THROWS_WITH(openApiDocument(routes, {}), Catch::Contains("noSuchOperation"));
  routes = Routes::table();
  routes.pop_back();  // an operation left without its route
  CHECK_THROWS_WITH(openApiDocument(routes, {}), Catch::Contains("has no route"));
}

TEST_CASE("openapi: the scene schema's fields are the parser's, object by object", "[openapi]") {
  const json doc = document();
  {
    ParseOptions options;  // the base scene is valid: each probe's error is the probe's own
    options.load_assets = false;
    options.base_dir = std::filesystem::temp_directory_path();
    REQUIRE_NOTHROW(parseScene(fullScene().dump(), options));
  }
  struct Probe {
    std::string pointer;  // the object that gets an unknown field
    std::string schemaName;
    json variant;  // replaces the object before the probe (null: keep)
  };
  const std::vector<Probe> probes = {
      {"", "Scene", nullptr},
      {"/film", "Film", nullptr},
      {"/camera", "PerspectiveCamera", nullptr},
      {"/camera", "OrthographicCamera", json{{"type", "orthographic"}}},
      {"/render", "RenderSettings", nullptr},
      {"/materials/d", "DiffuseMaterial", nullptr},
      {"/materials/m", "MirrorMaterial", nullptr},
      {"/materials/p", "PhongMaterial", nullptr},
      {"/materials/g", "DielectricMaterial", nullptr},
      {"/materials/f", "MicrofacetMaterial", nullptr},
      {"/materials/t/albedo", "Texture", nullptr},
      {"/materials/t/albedo/checker", "Checker", nullptr},
      {"/shapes/0", "MeshShape", nullptr},
      {"/shapes/0/transform/0", "TransformStep", nullptr},
      {"/shapes/0/transform/0/rotate", "Rotation", nullptr},
      {"/shapes/1", "SphereShape", nullptr},
      {"/shapes/2", "ObjShape", nullptr},
      {"/shapes/3", "GltfShape", nullptr},
      {"/shapes/4", "CurveShape", nullptr},
      {"/lights/0", "PointLight", nullptr},
      {"/lights/1", "DirectionalLight", nullptr},
      {"/lights/2", "EnvironmentLight", nullptr},
      {"/lights/3", "SpotLight", nullptr},
      {"/camera", "GltfCamera", json{{"type", "gltf"}, {"shape", 3}}},
  };
  for (const Probe& p : probes) {
    INFO("probe " << p.pointer << " vs " << p.schemaName);
    json s = fullScene();
    const json::json_pointer at(p.pointer);
    if (!p.variant.is_null()) s[at] = p.variant;
    s[at]["zz_not_a_field"] = 1;
    const std::string message = parseError(s);
    CHECK(message.find("unknown field 'zz_not_a_field'") != std::string::npos);
    CHECK(namesAfter(message, "valid fields: ") == propertyNames(schema(doc, p.schemaName)));
  }
  // The submission body is a scene plus `priority`.
  std::set<std::string> submission = propertyNames(schema(doc, "Scene"));
  submission.insert("priority");
  CHECK(propertyNames(schema(doc, "JobSubmission")) == submission);
}

TEST_CASE("openapi: the scene schema's names are the parser's (types, modes, filters, ...)", "[openapi]") {
  const json doc = document();
  struct Probe {
    std::string pointer, marker;
    std::set<std::string> documented;
  };
  const json& render = schema(doc, "RenderSettings")["properties"];
  const std::vector<Probe> probes = {
      {"/render/mode", "valid: ", enumOf(render["mode"])},
      {"/render/shading", "valid: ", enumOf(render["shading"])},
      {"/render/sampler", "valid: ", enumOf(render["sampler"])},
      {"/render/light_sampling", "valid: ", enumOf(render["light_sampling"])},
      {"/render/plan", "valid: ", enumOf(render["plan"])},
      {"/materials/t/albedo/filter", "valid: ", enumOf(schema(doc, "Texture")["properties"]["filter"])},
      {"/camera/type", "valid: ", constsOf(doc, schema(doc, "Camera")["oneOf"])},
      {"/materials/d/type", "valid: ", constsOf(doc, schema(doc, "Material")["oneOf"])},
      {"/shapes/0/type", "valid: ", constsOf(doc, schema(doc, "Shape")["oneOf"])},
      {"/lights/0/type", "valid: ", constsOf(doc, schema(doc, "Light")["oneOf"])},
  };
  for (const Probe& p : probes) {
    INFO("probe " << p.pointer);
    json s = fullScene();
    s[json::json_pointer(p.pointer)] = "zz_not_a_name";
    CHECK(namesAfter(parseError(s), p.marker) == p.documented);
  }
  // The discriminator mappings name the same types as the variants' consts.
  for (const char* name : {"Material", "Shape", "Light"}) {
    std::set<std::string> mapped;
    for (const auto& [k, v] : schema(doc, name)["discriminator"]["mapping"].items()) mapped.insert(k);
    CHECK(mapped == constsOf(doc, schema(doc, name)["oneOf"]));
  }
}

TEST_CASE("openapi: the limits are the server's", "[openapi]") {
  json doc = document();
  const json& s = doc["components"]["schemas"];
  CHECK(s["Film"]["properties"]["width"]["maximum"] == limits::kMaxFilmDimension);
  CHECK(s["RenderSettings"]["properties"]["spp"]["maximum"] == limits::kMaxSpp);
  CHECK(s["RenderSettings"]["properties"]["max_depth"]["maximum"] == limits::kMaxDepth);
  CHECK(s["Shapes"]["maxItems"] == limits::kMaxShapes);
  CHECK(s["Lights"]["maxItems"] == limits::kMaxLights);
  CHECK(s["Subdivide"]["maximum"] == limits::kMaxSubdivide);
  CHECK(doc["info"]["x-lucent-limits"]["max_pixels"] == limits::kMaxPixels);
  // A server started with lower limits documents those.
  OpenApiLimits lower;
  lower.max_body = 1000;
  lower.parse.max_dimension = 512;
  lower.parse.max_spp = 64;
  lower.parse.max_triangles = 99;
  doc = document(lower);
  CHECK(doc["components"]["schemas"]["Film"]["properties"]["height"]["maximum"] == 512);
  CHECK(doc["components"]["schemas"]["RenderSettings"]["properties"]["spp"]["maximum"] == 64);
  CHECK(doc["info"]["x-lucent-limits"]["max_triangles"] == 99);
  CHECK(doc["info"]["x-lucent-limits"]["max_body_bytes"] == 1000);
}

TEST_CASE("openapi: every documented route answers with a documented status, nothing else answers", "[openapi]") {
  test::TempDir data("openapi");
  test::Lucentd d(data.path(), {"--max-width", "2048"});
  const test::Reply served = test::get(d.port(), "/v1/openapi.json");
  REQUIRE(served.status == 200);
  CHECK(served.header("Content-Type").rfind("application/json", 0) == 0);
  const json doc = json::parse(served.body);
  CHECK(doc["components"]["schemas"]["Film"]["properties"]["width"]["maximum"] == 2048);

  const std::string scene = test::scene(16, 16, 2);
  const test::Reply sub = test::post(d.port(), "/v1/jobs", scene);
  REQUIRE(sub.status == 202);
  const std::string id = json::parse(sub.body)["id"].get<std::string>();
  REQUIRE(test::waitState(d.port(), id, [](const std::string& s) { return s == "done"; },
                          std::chrono::seconds(60)) == "done");

  httplib::Client c("127.0.0.1", d.port());
  c.set_read_timeout(20);
  // A stored blob, so the blob routes answer for a digest they have (the empty blob's SHA-256).
  const std::string digest = "e3b0c44298fc1c149afbf4c8996fb92427ae41e4649b934ca495991b7852b855";
  REQUIRE(c.Put("/v1/blobs/" + digest, "", "application/octet-stream")->status == 201);
  auto send = [&](const std::string& method, const std::string& path) {
    httplib::Request req;
    req.method = method;
    req.path = path;
    if (method == "POST") {
      req.body = scene;
      req.set_header("Content-Type", "application/json");
    }
    httplib::Response res;
    httplib::Error err = httplib::Error::Success;
    const bool ok = c.send(req, res, err);
    INFO(method << " " << path << ": " << httplib::to_string(err));
    REQUIRE(ok);
    return res;
  };
  const std::vector<std::string> methods = {"GET", "HEAD", "POST", "PUT", "PATCH", "DELETE", "OPTIONS"};
  std::vector<std::pair<std::string, std::string>> deletes;  // last: a DELETE changes the job
  int checked = 0;
  for (const auto& [tmpl, item] : doc["paths"].items()) {
    std::string path = tmpl;
    if (auto at = path.find("{id}"); at != std::string::npos) path.replace(at, 4, id);
    if (auto at = path.find("{sha256}"); at != std::string::npos) path.replace(at, 8, digest);
    std::string allow;
    for (const std::string& m : methods) {
      std::string lower = m;
      std::transform(lower.begin(), lower.end(), lower.begin(), ::tolower);
      if (!item.contains(lower)) continue;
      if (m != "OPTIONS") allow += (allow.empty() ? "" : ", ") + m;
    }
    for (const std::string& m : methods) {
      std::string lower = m;
      std::transform(lower.begin(), lower.end(), lower.begin(), ::tolower);
      if (m == "DELETE" && item.contains(lower)) {
        deletes.emplace_back(path, tmpl);
        continue;
      }
      const httplib::Response res = send(m, path);
      INFO(m << " " << path << " -> " << res.status << " " << res.body);
      if (item.contains(lower)) {
        // Documented: it answers, with a status its operation documents.
        CHECK(item[lower]["responses"].contains(std::to_string(res.status)));
        ++checked;
      } else {
        // Not documented: refused, naming the documented methods.
        CHECK(res.status == 405);
        CHECK(splitNames(res.get_header_value("Allow")) == splitNames(allow + ", OPTIONS"));
      }
    }
  }
  for (const auto& [path, tmpl] : deletes) {
    const httplib::Response res = send("DELETE", path);
    CHECK(doc["paths"][tmpl]["delete"]["responses"].contains(std::to_string(res.status)));
    ++checked;
  }
  CHECK(checked >= static_cast<int>(Routes::table().size()));
  // Paths that are not documented are not routes.
  const std::vector<std::string> undocumented = {"/v1/jobs/" + id + "/nope", "/v1/nope", "/v2/jobs", "/metrics/x",
                                                 "/v1/jobs/" + id + "/", "/v1/jobs//scene", "/healthz/", "/index.htm"};
  for (const std::string& p : undocumented) {
    for (const std::string m : {"GET", "POST", "OPTIONS"}) {
      const httplib::Response res = send(m, p);
      INFO(m << " " << p << " -> " << res.status << " " << res.body);
      CHECK(res.status == 404);
    }
  }
}
