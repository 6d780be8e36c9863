#pragma once
// The REST routes of CONTRACT §5, transport-free: a request in, a response out. HttpServer.cpp adapts
// cpp-httplib to this, the fuzzer and unit tests call it directly. Handlers only validate, enqueue and
// read state; every failure becomes the one error envelope here.
#include <atomic>
#include <chrono>
#include <functional>
#include <map>
#include <memory>
#include <mutex>
#include <optional>
#include <string>
#include <string_view>
#include <unordered_map>
#include <utility>
#include <vector>

#include "server/api/Api.h"
#include "server/jobs/JobService.h"
#include "server/jobs/Metrics.h"
#include "server/jobs/ResultStore.h"
#include "server/jobs/StorageHealth.h"

namespace lucent::server {

// Takes a request body piece by piece; false stops the reading.
using BodySink = std::function<bool(const char* data, std::size_t len)>;

struct HttpRequest {
  std::string method;  // upper case
  std::string path;    // decoded, without the query
  std::multimap<std::string, std::string> query;    // decoded
  std::multimap<std::string, std::string> headers;  // names lower-cased
  std::string body;
  // A route that streams its body (Routes::streamsBody: blob uploads, GLB jobs) reads it through this,
  // which the transport sets to hand the body to the sink as it arrives, never whole in memory; it
  // returns false when the body ended early (peer gone, timeout) or the sink stopped it. Unset (the
  // fuzzer, tests), readBody() hands over `body` in one piece.
  std::function<bool(const BodySink&)> read_body;
  bool readBody(const BodySink& sink) const {
    if (read_body) return read_body(sink);
    return body.empty() || sink(body.data(), body.size());
  }
  std::string header(const std::string& lowerName) const {
    auto it = headers.find(lowerName);
    return it == headers.end() ? std::string() : it->second;
  }
  std::string param(const std::string& name) const {
    auto it = query.find(name);
    return it == query.end() ? std::string() : it->second;
  }
};

// A long-lived body (server-sent events). next() waits up to `wait` for more; it returns false once the
// stream is complete (after appending its last bytes to `out`).
class EventStream {
public:
  virtual ~EventStream() = default;
  virtual bool next(std::string& out, std::chrono::milliseconds wait) = 0;
};

struct HttpResponse {
  int status = 200;
  std::string content_type = "application/json";
  std::string body;
  std::vector<std::pair<std::string, std::string>> headers;
  std::shared_ptr<EventStream> stream;  // set: body is streamed with chunked encoding
  // Set: the body is this file, sent in pieces with its Content-Length (a finished image: never the
  // whole file in memory, whatever the number of concurrent downloads).
  std::shared_ptr<const StoredFile> file;
  // Set: the body is these bytes, shared with a cache (an encoded image), sent without a copy.
  std::shared_ptr<const std::string> shared_body;
  bool close = false;                   // ask the transport to close the connection afterwards
};

// One (method, path) the server answers. Routes::dispatch goes through this table and the OpenAPI
// document's `paths` are generated from it (server/http/OpenApi.h), so the two cannot disagree.
// OPTIONS (CORS preflight) is answered on every path of the table.
struct RouteSpec {
  std::string_view method;     // upper case: GET, HEAD, POST, DELETE
  std::string_view path;       // an OpenAPI path template; `{id}` matches one path segment
  std::string_view operation;  // its operationId in server/http/openapi/lucentd.openapi.json
  bool auth;                   // needs the bearer token when --token-file is set
};

struct RoutesOptions {
  std::optional<std::string> token;         // bearer token; none = open
  std::vector<std::string> cors_origins;    // exact origins allowed, "*" = any
  int max_streams = 8;                      // concurrent SSE streams; 503 past it
  std::size_t max_headers = 100;            // 431 past it
  std::chrono::seconds heartbeat{15};       // SSE comment line to detect dead peers
  // /healthz answers 503 while it reports a failing area, /metrics has its series; nullptr: always ok.
  const StorageHealth* storage = nullptr;
};

class Routes {
public:
  Routes(JobService& service, ResultStore& store, Metrics& metrics, Logger& log, RoutesOptions options);

  // Checks that need no body (auth, header count, declared length). A value = answer it now, unread body.
  std::optional<HttpResponse> precheck(const HttpRequest& req) const;
  // Full dispatch (includes precheck). Never throws.
  HttpResponse handle(const HttpRequest& req);
  // CORS headers for this request's origin (empty when not allowed). Never copies request bytes.
  std::vector<std::pair<std::string, std::string>> corsHeaders(const HttpRequest& req) const;
  std::size_t maxBody() const { return service_.limits().max_body; }
  // The route streams its body to disk (PUT /v1/blobs/{sha256}; POST /v1/jobs with a GLB): the transport
  // sets HttpRequest::read_body instead of reading the body into HttpRequest::body.
  bool streamsBody(const HttpRequest& req) const;
  // The most body bytes the request's route takes: the blob limit for streamed bodies, maxBody() else.
  std::uint64_t bodyLimit(const HttpRequest& req) const;
  // The largest of every route's limit (the transport's own cap).
  std::uint64_t largestBody() const;

  static HttpResponse error(const ApiError& e);
  // Every route, in dispatch order.
  static const std::vector<RouteSpec>& table();

private:
  struct Route {
    RouteSpec spec;
    HttpResponse (*handler)(Routes& self, const HttpRequest& req, const std::string& id);
  };
  static const std::vector<Route>& routes();
  // The route of this method and path (nullptr: none) and the path's `{id}` segment.
  static const Route* find(const std::string& method, const std::string& path, std::string* id = nullptr);

  HttpResponse dispatch(const HttpRequest& req);
  HttpResponse preflight(const HttpRequest& req) const;
  HttpResponse page() const;
  HttpResponse openApi();
  HttpResponse scene(const std::string& id);
  HttpResponse thumbnail(const HttpRequest& req, const std::string& id);
  HttpResponse submit(const HttpRequest& req);
  HttpResponse status(const std::string& id);
  HttpResponse list(const HttpRequest& req);
  HttpResponse cancel(const std::string& id);
  HttpResponse image(const HttpRequest& req, const std::string& id);
  HttpResponse events(const std::string& id);
  HttpResponse convergence(const std::string& id);
  HttpResponse validate(const HttpRequest& req);
  HttpResponse metrics();
  HttpResponse health() const;
  std::vector<std::string> remoteStorage() const;
  // Blob routes and GLB jobs (BlobRoutes.cpp).
  HttpResponse putBlob(const HttpRequest& req, const std::string& digest);
  HttpResponse getBlob(const HttpRequest& req, const std::string& digest);
  HttpResponse missingBlobs(const HttpRequest& req);
  HttpResponse submitGlb(const HttpRequest& req, std::optional<int> priority);
  // The early answer of a streamed route, from its header alone (digest, length, quota); nullopt: read on.
  std::optional<HttpResponse> blobPrecheck(const HttpRequest& req) const;
  void renderBlobMetrics(std::string& out) const;
  bool authorized(const HttpRequest& req) const;
  JobRecord mustGet(const std::string& id);

  JobService& service_;
  ResultStore& store_;
  Metrics& metrics_;
  Logger& log_;
  RoutesOptions options_;
  std::shared_ptr<std::atomic<int>> streams_ = std::make_shared<std::atomic<int>>(0);

  struct Encoded {
    std::uint64_t spp = 0;
    std::string bytes;
  };
  std::mutex cacheMutex_;
  struct SharedEncoded {
    std::uint64_t spp = 0;
    std::shared_ptr<const std::string> bytes;
  };
  std::unordered_map<std::string, SharedEncoded> encoded_;  // key: id + format; images not in the store
  std::unordered_map<std::string, std::shared_ptr<std::mutex>> encoding_;  // key@spp: held while encoding it
  std::unordered_map<std::string, Encoded> thumbnails_;  // key: id + size; every state
  std::string openApi_;  // generated once: the limits do not change while the server runs
};

std::string statusJson(const JobRecord& r);  // the GET /v1/jobs/ID document
std::uint64_t reportSpp(const JobRecord& r);  // samples per pixel of the record's report (0 if none)

}  // namespace lucent::server
