// The route table and the handlers added with it (OpenAPI document, job scene, thumbnails, the page).
// Dispatch goes through routes() only; the OpenAPI document's paths are generated from table(), so a
// route the server answers is always documented and a documented route always answers.
#include <algorithm>
#include <cmath>
#include <nlohmann/json.hpp>

#include "renderer/image/ImageIO.h"
#include "server/http/Routes.h"
#include "server/http/WebPage.h"

namespace lucent::server {
using nlohmann::json;

namespace {

// Matches "/v1/jobs/{id}/image" against "/v1/jobs/0123456789abcdef/image"; `{id}` (or `{sha256}`) is
// one non-empty segment, returned in `id`.
bool matchPath(std::string_view tmpl, std::string_view path, std::string* id) {
  std::size_t t = 0, p = 0;
  while (t < tmpl.size() && p < path.size()) {
    if (tmpl[t] == '{') {
      const std::size_t close = tmpl.find('}', t);
      const std::size_t end = std::min(path.find('/', p), path.size());
      if (end == p) return false;
      if (id) *id = std::string(path.substr(p, end - p));
      t = close + 1;
      p = end;
      continue;
    }
    if (tmpl[t] != path[p]) return false;
    ++t;
    ++p;
  }
  return t == tmpl.size() && p == path.size();
}

}  // namespace

const std::vector<Routes::Route>& Routes::routes() {
  using R = Routes;
  using Q = const HttpRequest&;
  using I = const std::string&;
  static const std::vector<Route> kRoutes = {
      {{"GET", "/", "webPage", false}, [](R& r, Q, I) { return r.page(); }},
      {{"HEAD", "/", "webPageHead", false}, [](R& r, Q, I) { return r.page(); }},
      {{"GET", "/index.html", "webPageAlias", false}, [](R& r, Q, I) { return r.page(); }},
      {{"HEAD", "/index.html", "webPageAliasHead", false}, [](R& r, Q, I) { return r.page(); }},
      {{"GET", "/healthz", "health", false}, [](R& r, Q, I) { return r.health(); }},
      {{"GET", "/metrics", "metrics", true}, [](R& r, Q, I) { return r.metrics(); }},
      {{"GET", "/v1/openapi.json", "openApiDocument", false}, [](R& r, Q, I) { return r.openApi(); }},
      {{"POST", "/v1/validate", "validateScene", true}, [](R& r, Q q, I) { return r.validate(q); }},
      {{"POST", "/v1/jobs", "submitJob", true}, [](R& r, Q q, I) { return r.submit(q); }},
      {{"GET", "/v1/jobs", "listJobs", true}, [](R& r, Q q, I) { return r.list(q); }},
      {{"GET", "/v1/jobs/{id}", "getJob", true}, [](R& r, Q, I id) { return r.status(id); }},
      {{"DELETE", "/v1/jobs/{id}", "cancelJob", true}, [](R& r, Q, I id) { return r.cancel(id); }},
      {{"GET", "/v1/jobs/{id}/image", "getJobImage", true}, [](R& r, Q q, I id) { return r.image(q, id); }},
      {{"GET", "/v1/jobs/{id}/thumbnail", "getJobThumbnail", true},
       [](R& r, Q q, I id) { return r.thumbnail(q, id); }},
      {{"GET", "/v1/jobs/{id}/scene", "getJobScene", true}, [](R& r, Q, I id) { return r.scene(id); }},
      {{"GET", "/v1/jobs/{id}/events", "getJobEvents", true}, [](R& r, Q, I id) { return r.events(id); }},
      {{"GET", "/v1/jobs/{id}/convergence", "getJobConvergence", true},
       [](R& r, Q, I id) { return r.convergence(id); }},
      {{"POST", "/v1/blobs/missing", "findMissingBlobs", true}, [](R& r, Q q, I) { return r.missingBlobs(q); }},
      {{"PUT", "/v1/blobs/{sha256}", "putBlob", true}, [](R& r, Q q, I d) { return r.putBlob(q, d); }},
      {{"GET", "/v1/blobs/{sha256}", "getBlob", true}, [](R& r, Q q, I d) { return r.getBlob(q, d); }},
      {{"HEAD", "/v1/blobs/{sha256}", "headBlob", true}, [](R& r, Q q, I d) { return r.getBlob(q, d); }},
  };
  return kRoutes;
}

const std::vector<RouteSpec>& Routes::table() {
  static const std::vector<RouteSpec> kSpecs = [] {
    std::vector<RouteSpec> specs;
    for (const Route& r : routes()) specs.push_back(r.spec);
    return specs;
  }();
  return kSpecs;
}

namespace {
// OpenAPI's rule: a concrete path is matched before a templated one, so /v1/blobs/missing is never
// /v1/blobs/{sha256} with the digest "missing" (a GET there is 405, as the document says).
bool concretePath(const std::vector<RouteSpec>& specs, std::string_view path) {
  for (const RouteSpec& r : specs)
    if (r.path == path && r.path.find('{') == std::string_view::npos) return true;
  return false;
}
bool routeMatches(const RouteSpec& spec, std::string_view path, bool concrete, std::string* id) {
  return concrete ? spec.path == path : matchPath(spec.path, path, id);
}
}  // namespace

const Routes::Route* Routes::find(const std::string& method, const std::string& path, std::string* id) {
  const bool concrete = concretePath(table(), path);
  for (const Route& r : routes())
    if (r.spec.method == method && routeMatches(r.spec, path, concrete, id)) return &r;
  return nullptr;
}

HttpResponse Routes::dispatch(const HttpRequest& req) {
  std::string id;
  if (const Route* r = find(req.method, req.path, &id)) return r->handler(*this, req, id);
  // A known path with another method: 405 naming the methods it has; a preflight for any known path.
  const bool concrete = concretePath(table(), req.path);
  std::string allow;
  for (const Route& r : routes())
    if (routeMatches(r.spec, req.path, concrete, nullptr) && allow.find(r.spec.method) == std::string::npos)
      allow += std::string(allow.empty() ? "" : ", ") + std::string(r.spec.method);
  if (allow.empty()) throw ApiError(404, "not_found", "no such route");
  if (req.method == "OPTIONS") return preflight(req);
  HttpResponse res = error(ApiError(405, "method_not_allowed", "use " + allow));
  res.headers.emplace_back("Allow", allow + ", OPTIONS");
  return res;
}

HttpResponse Routes::preflight(const HttpRequest& req) const {
  HttpResponse r;
  r.status = 204;
  r.content_type.clear();
  if (!corsHeaders(req).empty()) {
    r.headers.emplace_back("Access-Control-Allow-Methods", "GET, HEAD, POST, PUT, DELETE, OPTIONS");
    r.headers.emplace_back("Access-Control-Allow-Headers", "Authorization, Content-Type");
    r.headers.emplace_back("Access-Control-Max-Age", "600");
  }
  return r;
}

HttpResponse Routes::page() const {
  HttpResponse r;
  r.content_type = "text/html; charset=utf-8";
  r.body = std::string(webPageHtml());
  r.headers.emplace_back("Content-Security-Policy",
                         "default-src 'self'; img-src 'self' blob: data:; style-src 'self' 'unsafe-inline'; "
                         "script-src 'self' 'unsafe-inline'; connect-src 'self'");
  r.headers.emplace_back("X-Content-Type-Options", "nosniff");
  return r;
}

HttpResponse Routes::openApi() {
  HttpResponse r;
  r.body = openApi_;
  r.headers.emplace_back("Cache-Control", "no-cache");
  return r;
}

HttpResponse Routes::scene(const std::string& id) {
  JobRecord r = mustGet(id);
  HttpResponse res;
  res.body = std::move(r.scene);
  return res;
}

HttpResponse Routes::thumbnail(const HttpRequest& req, const std::string& id) {
  JobRecord r = mustGet(id);
  int size = 96;
  if (std::string s = req.param("size"); !s.empty()) {
    char* end = nullptr;
    const long v = std::strtol(s.c_str(), &end, 10);
    if (*end != '\0' || v < 16 || v > 512)
      throw ApiError(400, "bad_request", "size must be an integer in [16, 512]", std::string("/size"));
    size = static_cast<int>(v);
  }
  const std::string key = id + ":" + std::to_string(size);
  auto answer = [](std::string bytes, std::uint64_t spp) {
    HttpResponse res;
    res.content_type = "image/png";
    res.body = std::move(bytes);
    res.headers.emplace_back("X-Lucent-Spp", std::to_string(spp));
    return res;
  };
  auto cached = [&](std::uint64_t spp) -> std::optional<std::string> {
    std::lock_guard lock(cacheMutex_);
    auto it = thumbnails_.find(key);
    if (it == thumbnails_.end() || it->second.spp != spp) return std::nullopt;
    return it->second.bytes;
  };
  // The source: the stored final image once the job ended (its spp is in the record, so a cached
  // thumbnail is found without reading the file), else the latest partial one.
  std::optional<LiveImage> live;
  std::uint64_t spp = 0;
  if (isTerminal(r.state)) {
    spp = reportSpp(r);
  } else {
    live = service_.queue().latestImage(id);
    if (!live) throw ApiError(404, "no_image", "no pass of this job has finished yet");
    spp = live->spp;
  }
  if (auto hit = cached(spp)) return answer(std::move(*hit), spp);
  std::optional<Image> thumb;
  if (live) {
    thumb = shrinkImage(*live->image, size);
  } else {
    // The stored EXR, read strip by strip: a finished 4K job's thumbnail never decodes its whole image.
    const std::filesystem::path exr = store_.imagePath(id, /*exr=*/true);
    std::error_code ec;
    if (std::filesystem::exists(exr, ec)) {
      thumb = readImageShrunk(exr, size);
    } else if ((live = service_.queue().latestImage(id))) {
      thumb = shrinkImage(*live->image, size);
      spp = live->spp;
    } else {
      throw ApiError(404, "no_image", "this job has no image");
    }
  }
  std::string png = encodeImage(*thumb, ImageFormat::Png);
  {
    std::lock_guard lock(cacheMutex_);
    if (thumbnails_.size() > 512) thumbnails_.clear();  // bounded: a cache, not a store
    thumbnails_[key] = {spp, png};
  }
  return answer(std::move(png), spp);
}

}  // namespace lucent::server
