#pragma once
// GET /v1/openapi.json: the OpenAPI 3.1 description of the REST API. Its `paths` are generated from the
// route table the server dispatches through (routeTable() in Routes.h), so a route cannot exist without
// its documentation or the other way round; the operations, schemas and error envelope come from
// openapi/lucentd.openapi.json (embedded at build time), with the limits of this server filled in.
#include <cstddef>
#include <string>
#include <string_view>
#include <vector>

#include "renderer/scene/SceneParser.h"

namespace lucent::server {

struct RouteSpec;

struct OpenApiLimits {
  std::size_t max_body = 8u << 20;  // request bytes (413 past it)
  ParseLimits parse;                // film, spp, triangles, JSON depth as configured
};

// The document as JSON text. Throws std::logic_error when the route table and the operations of the
// embedded document disagree (an operation without a route, a route without an operation): a build of
// lucentd with such a mismatch fails every server test at start-up.
std::string openApiDocument(const std::vector<RouteSpec>& routes, const OpenApiLimits& limits);

// The embedded source document (before paths are generated), for tests.
std::string_view openApiSource();

}  // namespace lucent::server
