#include "server/http/Routes.h"

#include <condition_variable>
#include <deque>
#include <nlohmann/json.hpp>
#include <regex>
#include <sstream>

#include "renderer/core/Error.h"
#include "renderer/image/ImageIO.h"
#include "server/http/OpenApi.h"

namespace lucent::server {
using nlohmann::json;

namespace {

bool isJobId(const std::string& s) {
  if (s.size() != 16) return false;
  for (char c : s)
    if (!((c >= '0' && c <= '9') || (c >= 'a' && c <= 'f'))) return false;
  return true;
}

// Constant-time in the secret's content: every byte is compared whatever the first mismatch.
bool constantTimeEquals(const std::string& a, const std::string& b) {
  std::size_t n = std::max(a.size(), b.size());
  unsigned char diff = a.size() == b.size() ? 0 : 1;
  for (std::size_t i = 0; i < n; ++i) {
    unsigned char x = i < a.size() ? static_cast<unsigned char>(a[i]) : 0;
    unsigned char y = i < b.size() ? static_cast<unsigned char>(b[i]) : 0;
    diff |= static_cast<unsigned char>(x ^ y);
  }
  return diff == 0;
}

HttpResponse jsonResponse(int status, std::string body) {
  HttpResponse r;
  r.status = status;
  r.body = std::move(body);
  return r;
}

json parseOr(const std::string& text, json fallback) {
  if (text.empty()) return fallback;
  json j = json::parse(text, nullptr, false);
  return j.is_discarded() ? fallback : j;
}

std::string sseFrame(const std::string& type, const std::string& data) {
  // Data never contains a raw newline: it is compact JSON from our own encoder.
  return "event: " + type + "\ndata: " + data + "\n\n";
}

std::string finalEventData(const JobRecord& r) {
  json j = parseOr(r.report, json::object());
  if (!j.is_object()) j = json::object();
  j["state"] = std::string(stateName(r.state));
  if (!r.error.empty()) j["error"] = r.error;
  if (!r.error_code.empty()) j["error_code"] = r.error_code;
  return j.dump(-1, ' ', false, json::error_handler_t::replace);
}

// The per-connection SSE queue. Events arrive on the publisher's thread and wait here for the HTTP
// thread. Bounded: under a slow reader, older progress events are dropped (each one supersedes the
// previous); image and final events are kept.
class JobEventStream final : public EventStream {
public:
  JobEventStream(std::shared_ptr<std::atomic<int>> counter, Metrics& metrics, std::chrono::seconds heartbeat)
      : counter_(std::move(counter)), metrics_(metrics), heartbeat_(heartbeat) {}
  ~JobEventStream() override {
    subscription_.reset();  // first: no callback may run into a dying object
    counter_->fetch_sub(1);
    metrics_.sseClosed();
  }
  void attach(std::unique_ptr<Subscription> s) { subscription_ = std::move(s); }
  void push(const std::string& type, const std::string& data) {
    {
      std::lock_guard lock(mutex_);
      if (finalQueued_) return;
      if (type == "progress" && !frames_.empty() && frames_.size() >= kMaxFrames) {
        for (auto it = frames_.begin(); it != frames_.end(); ++it)
          if (it->first == "progress") {
            frames_.erase(it);
            break;
          }
      }
      if (frames_.size() >= 4 * kMaxFrames) frames_.pop_front();  // hard bound whatever the types
      frames_.emplace_back(type, data);
      if (type == "done" || type == "failed" || type == "cancelled") finalQueued_ = true;
    }
    cv_.notify_one();
  }
  bool next(std::string& out, std::chrono::milliseconds wait) override {
    std::unique_lock lock(mutex_);
    if (!cv_.wait_for(lock, wait, [&] { return !frames_.empty(); })) {
      // A comment line now and then: the only way to notice a peer that went away without a FIN.
      if (std::chrono::steady_clock::now() - lastWrite_ >= heartbeat_) {
        out += ": keepalive\n\n";
        lastWrite_ = std::chrono::steady_clock::now();
      }
      return true;
    }
    lastWrite_ = std::chrono::steady_clock::now();
    while (!frames_.empty()) {
      auto [type, data] = std::move(frames_.front());
      frames_.pop_front();
      out += sseFrame(type, data);
      if (type == "done" || type == "failed" || type == "cancelled") return false;
    }
    return true;
  }

private:
  static constexpr std::size_t kMaxFrames = 64;
  std::shared_ptr<std::atomic<int>> counter_;
  Metrics& metrics_;
  std::chrono::seconds heartbeat_;
  std::unique_ptr<Subscription> subscription_;
  std::mutex mutex_;
  std::condition_variable cv_;
  std::deque<std::pair<std::string, std::string>> frames_;
  bool finalQueued_ = false;
  std::chrono::steady_clock::time_point lastWrite_ = std::chrono::steady_clock::now();
};

}  // namespace

std::uint64_t reportSpp(const JobRecord& r) {
  json rep = parseOr(r.report, json::object());
  if (rep.is_object() && rep.contains("progress") && rep["progress"].is_object() &&
      rep["progress"].value("spp", json(0)).is_number_unsigned())
    return rep["progress"]["spp"].get<std::uint64_t>();
  return 0;
}

// Whether the job's plan denoises (render.denoise on a mode that can).
bool denoises(const JobRecord& r) {
  const json rep = parseOr(r.report, json::object());
  if (!rep.is_object() || !rep.contains("plan") || !rep["plan"].is_object()) return false;
  const json& p = rep["plan"];
  return p.contains("denoise") && p["denoise"].is_object() && p["denoise"].value("enabled", false);
}

// The spp of a finished job's denoised image (the report's denoise.spp; the job's spp otherwise).
std::uint64_t denoisedSpp(const JobRecord& r) {
  const json rep = parseOr(r.report, json::object());
  if (rep.is_object() && rep.contains("denoise") && rep["denoise"].is_object() &&
      rep["denoise"].value("spp", json(0)).is_number_unsigned() && rep["denoise"]["spp"].get<std::uint64_t>() > 0)
    return rep["denoise"]["spp"].get<std::uint64_t>();
  return reportSpp(r);
}

std::string statusJson(const JobRecord& r) {
  json j = parseOr(r.report, json::object());
  if (!j.is_object()) j = json::object();
  j["id"] = r.id;
  j["state"] = std::string(stateName(r.state));
  if (!r.mode.empty()) j["mode"] = r.mode;
  if (!j.contains("progress"))
    j["progress"] = {{"spp", 0}, {"target_spp", 0}, {"seconds", 0}, {"eta_seconds", nullptr}};
  if (!j.contains("error_estimate")) j["error_estimate"] = nullptr;
  if (!j.contains("plan")) j["plan"] = json::object();
  if (!j.contains("counters")) j["counters"] = json::object();
  if (!r.error.empty()) j["error"] = r.error;
  // A coded error: why it failed, or (queued) why its last attempt was given back to be retried.
  if (!r.error_code.empty()) j["error_code"] = r.error_code;
  if (r.retries > 0) j["retries"] = r.retries;
  if (isTerminal(r.state) && j["progress"].is_object()) j["progress"]["eta_seconds"] = 0;
  j["priority"] = r.priority;
  j["created_at"] = r.created;
  j["started_at"] = r.started > 0 ? json(r.started) : json(nullptr);
  j["finished_at"] = r.finished > 0 ? json(r.finished) : json(nullptr);
  j["attempts"] = r.attempts;
  if (r.cancel_requested && !isTerminal(r.state)) j["cancel_requested"] = true;
  const std::string base = "/v1/jobs/" + r.id;
  j["links"] = {{"self", base}, {"image", base + "/image?format=png"}, {"exr", base + "/image?format=exr"},
                {"thumbnail", base + "/thumbnail"}, {"scene", base + "/scene"}, {"events", base + "/events"},
                {"convergence", base + "/convergence"}, {"preview", "/?job=" + r.id}};
  if (denoises(r)) {
    j["links"]["raw"] = base + "/image?format=png&variant=raw";
    j["links"]["raw_exr"] = base + "/image?format=exr&variant=raw";
  }
  return j.dump(-1, ' ', false, json::error_handler_t::replace);
}

Routes::Routes(JobService& service, ResultStore& store, Metrics& metrics, Logger& log, RoutesOptions options)
    : service_(service), store_(store), metrics_(metrics), log_(log), options_(std::move(options)),
      openApi_(openApiDocument(table(), OpenApiLimits{service.limits().max_body, service.limits().parse})) {}

HttpResponse Routes::error(const ApiError& e) {
  HttpResponse r = jsonResponse(e.status(), errorEnvelope(e));
  if (e.retryAfter() > 0) r.headers.emplace_back("Retry-After", std::to_string(e.retryAfter()));
  if (e.status() == 401) r.headers.emplace_back("WWW-Authenticate", "Bearer realm=\"lucentd\"");
  return r;
}

bool Routes::authorized(const HttpRequest& req) const {
  if (!options_.token) return true;
  if (req.method == "OPTIONS") return true;  // preflights carry no credentials by design
  if (const Route* r = find(req.method, req.path); r && !r->spec.auth) return true;
  std::string auth = req.header("authorization");
  std::string presented;
  if (auth.rfind("Bearer ", 0) == 0) presented = auth.substr(7);
  else presented = req.param("access_token");  // EventSource cannot set headers
  return !presented.empty() && constantTimeEquals(presented, *options_.token);
}

std::vector<std::pair<std::string, std::string>> Routes::corsHeaders(const HttpRequest& req) const {
  std::vector<std::pair<std::string, std::string>> h;
  const std::string origin = req.header("origin");
  if (origin.empty() || options_.cors_origins.empty()) return h;
  for (const auto& allowed : options_.cors_origins) {
    if (allowed == "*" || allowed == origin) {
      // The configured value is sent, not the request's bytes: nothing from the request is reflected.
      h.emplace_back("Access-Control-Allow-Origin", allowed);
      h.emplace_back("Vary", "Origin");
      return h;
    }
  }
  return h;
}

std::optional<HttpResponse> Routes::precheck(const HttpRequest& req) const {
  if (req.headers.size() > options_.max_headers)
    return error(ApiError(431, "headers_too_large", "more than " + std::to_string(options_.max_headers) + " headers"));
  if (!authorized(req)) return error(ApiError(401, "unauthorized", "missing or wrong bearer token"));
  if (streamsBody(req)) return blobPrecheck(req);
  const std::string cl = req.header("content-length");
  if (!cl.empty()) {
    char* end = nullptr;
    errno = 0;
    unsigned long long n = std::strtoull(cl.c_str(), &end, 10);
    if (errno != 0 || end == cl.c_str() || *end != '\0' || n > maxBody()) {
      HttpResponse r = error(ApiError(413, "too_large", "request body exceeds " + std::to_string(maxBody()) + " bytes"));
      r.close = true;  // the body stays unread: this connection cannot carry another request
      return r;
    }
  }
  return std::nullopt;
}

HttpResponse Routes::handle(const HttpRequest& req) {
  HttpResponse res;
  try {
    if (auto early = precheck(req)) res = std::move(*early);
    else res = dispatch(req);
  } catch (const ApiError& e) {
    res = error(e);
  } catch (const QueueUnavailable& e) {
    res = error(ApiError(503, "unavailable", e.what()).withRetryAfter(2));
  } catch (const StorageFailure& e) {
    // The job database's disk refused the write: nothing changed (docs/api.md, "Storage failures").
    res = error(ApiError(507, e.code(), std::string("storage: ") + e.what()).withRetryAfter(10));
  } catch (const SceneError& e) {
    res = error(ApiError(422, "invalid_scene", e.what(), e.pointer()));
  } catch (const std::exception& e) {
    log_.log(LogLevel::Error, "handler_failed", {{"path", req.path}, {"error", e.what()}});
    res = error(ApiError(500, "internal", "internal error"));
  }
  for (auto& h : corsHeaders(req)) res.headers.push_back(std::move(h));
  return res;
}

JobRecord Routes::mustGet(const std::string& id) {
  if (!isJobId(id)) throw ApiError(404, "not_found", "no job with this id");
  auto r = service_.queue().get(id);
  if (!r) throw ApiError(404, "not_found", "no job with this id");
  return *r;
}

HttpResponse Routes::submit(const HttpRequest& req) {
  std::optional<int> priority;
  auto parsePriority = [](const std::string& text, const char* pointer) {
    char* end = nullptr;
    errno = 0;
    long v = std::strtol(text.c_str(), &end, 10);
    if (text.empty() || errno != 0 || *end != '\0' || v < -1000 || v > 1000)
      throw ApiError(422, "invalid_priority", "priority must be an integer in [-1000, 1000]", std::string(pointer));
    return static_cast<int>(v);
  };
  if (req.query.count("priority")) priority = parsePriority(req.param("priority"), "/priority");
  if (streamsBody(req)) return submitGlb(req, priority);
  std::string body = req.body;
  // A top-level "priority" field is the API's, not the scene's: take it out before strict parsing.
  if (body.find("\"priority\"") != std::string::npos &&
      jsonNestingDepth(body, service_.limits().parse.max_depth_json) <= service_.limits().parse.max_depth_json) {
    json doc = json::parse(body, nullptr, false);
    if (doc.is_object() && doc.contains("priority")) {
      const json& pr = doc["priority"];
      if (!pr.is_number_integer() || pr.get<long long>() < -1000 || pr.get<long long>() > 1000)
        throw ApiError(422, "invalid_priority", "priority must be an integer in [-1000, 1000]", "/priority");
      if (!priority) priority = pr.get<int>();
      doc.erase("priority");
      body = doc.dump();
    }
  }
  JobRecord r = service_.submit(body, priority);
  metrics_.countTransition(JobState::Queued);
  log_.log(LogLevel::Info, "job", {{"id", r.id}, {"state", "queued"}, {"mode", r.mode}}, {{"priority", r.priority}});
  HttpResponse res = jsonResponse(202, json{{"id", r.id}, {"state", "queued"}}.dump());
  res.headers.emplace_back("Location", "/v1/jobs/" + r.id);
  return res;
}

HttpResponse Routes::status(const std::string& id) { return jsonResponse(200, statusJson(mustGet(id))); }

HttpResponse Routes::list(const HttpRequest& req) {
  std::size_t limit = 100;
  if (std::string l = req.param("limit"); !l.empty()) {
    char* end = nullptr;
    errno = 0;
    unsigned long v = std::strtoul(l.c_str(), &end, 10);
    if (errno != 0 || *end != '\0' || l[0] == '-' || v == 0 || v > 1000)
      throw ApiError(400, "bad_request", "limit must be an integer in [1, 1000]", std::string("/limit"));
    limit = v;
  }
  // The cursor is a job id, not an offset: jobs submitted while a client pages never shift its pages.
  const std::string before = req.param("before");
  if (req.query.count("before") && !isJobId(before))
    throw ApiError(400, "bad_request", "before must be a job id (16 hex digits)", std::string("/before"));
  std::vector<JobRecord> page;
  try {
    page = service_.queue().list(limit, before);
  } catch (const UnknownCursor&) {
    throw ApiError(400, "bad_request", "before names no job", std::string("/before"));
  }
  std::string out = "[";
  bool first = true;
  for (const auto& r : page) {
    if (!first) out += ',';
    first = false;
    out += statusJson(r);
  }
  HttpResponse res = jsonResponse(200, out + "]");
  if (page.size() == limit)  // maybe more: the next page starts after this one's last job
    res.headers.emplace_back("Link", "</v1/jobs?limit=" + std::to_string(limit) + "&before=" + page.back().id +
                                         ">; rel=\"next\"");
  return res;
}

HttpResponse Routes::cancel(const std::string& id) {
  if (!isJobId(id)) throw ApiError(404, "not_found", "no job with this id");
  auto r = service_.queue().cancel(id);
  if (!r) throw ApiError(404, "not_found", "no job with this id");
  if (r->state == JobState::Cancelled) {
    metrics_.countTransition(JobState::Cancelled);
    log_.log(LogLevel::Info, "job", {{"id", id}, {"state", "cancelled"}});
  }
  return jsonResponse(200, statusJson(*r));
}

HttpResponse Routes::image(const HttpRequest& req, const std::string& id) {
  JobRecord r = mustGet(id);
  std::string fmt = req.param("format");
  if (fmt.empty()) fmt = "png";
  if (fmt != "png" && fmt != "exr")
    throw ApiError(400, "bad_request", "format must be png or exr", std::string("/format"));
  const bool exr = fmt == "exr";
  // variant: raw | denoised; a denoising job's default is its denoised image. A job that does not
  // denoise has its raw image only.
  const std::string variant = req.param("variant");
  if (!variant.empty() && variant != "raw" && variant != "denoised")
    throw ApiError(400, "bad_request", "variant must be raw or denoised", std::string("/variant"));
  const bool denoising = denoises(r);
  if (variant == "denoised" && !denoising)
    throw ApiError(404, "not_denoised", "this job does not denoise (render.denoise is false, or its mode cannot)");
  const bool wantDenoised = denoising && variant != "raw";
  HttpResponse res;
  res.content_type = exr ? "image/x-exr" : "image/png";
  res.headers.emplace_back("Cache-Control", "no-store");
  res.headers.emplace_back("X-Lucent-Variant", wantDenoised ? "denoised" : "raw");
  if (isTerminal(r.state)) {
    // A denoised job's files: image.* the denoised image, raw.* the raw one. A denoising job that ended
    // before it was denoised (cancelled, failed) has image.* alone, and that is its raw image.
    const bool denoisedFiles = denoising && store_.hasImage(id, exr, true);
    if (wantDenoised && !denoisedFiles && store_.hasImage(id, exr))
      throw ApiError(404, "not_denoised", "the job ended before its image was denoised; variant=raw has it");
    if (auto file = store_.openImage(id, exr, denoisedFiles && !wantDenoised)) {
      res.file = std::move(file);
      res.headers.emplace_back("X-Lucent-Spp", std::to_string(wantDenoised ? denoisedSpp(r) : reportSpp(r)));
      return res;
    }
  }
  // The latest image not in the store (a partial one, or a finished one in scale-out mode, where it
  // lives in Redis), encoded once per spp and shared by every answer. The spp is asked first: an
  // unchanged image is answered from the cache without reading its pixels (4K floats are 100 MB).
  JobQueue& queue = service_.queue();
  const auto latestSpp = [&]() { return wantDenoised ? queue.latestDenoisedImageSpp(id) : queue.latestImageSpp(id); };
  const auto latest = [&]() { return wantDenoised ? queue.latestDenoisedImage(id) : queue.latestImage(id); };
  const std::string key = id + (exr ? ":exr" : ":png") + (wantDenoised ? ":d" : "");
  const auto fromCache = [&](std::uint64_t spp) -> bool {
    std::lock_guard lock(cacheMutex_);
    auto it = encoded_.find(key);
    if (it == encoded_.end() || it->second.spp != spp) return false;
    res.shared_body = it->second.bytes;
    res.headers.emplace_back("X-Lucent-Spp", std::to_string(spp));
    return true;
  };
  const std::optional<std::uint64_t> spp = latestSpp();
  if (spp && fromCache(*spp)) return res;
  // One reader and encoder per (key, spp): the clients of an "image" event ask at once, and all but the
  // first wait for it and find the image in the cache. A request for a newer spp does not wait.
  std::shared_ptr<std::mutex> encoding;
  const std::string encodingKey = key + "@" + std::to_string(spp.value_or(0));
  {
    std::lock_guard lock(cacheMutex_);
    auto& m = encoding_[encodingKey];
    if (!m) m = std::make_shared<std::mutex>();
    encoding = m;
  }
  // On every way out (a cache hit, an encoding, a 404 or a throw), once the lock is released: the entry
  // goes unless a later request already made a new one, so the map holds only the keys being encoded.
  struct Release {
    Routes& routes;
    const std::string& key;
    const std::shared_ptr<std::mutex>& mutex;
    ~Release() {
      std::lock_guard lock(routes.cacheMutex_);
      auto it = routes.encoding_.find(key);
      if (it != routes.encoding_.end() && it->second == mutex) routes.encoding_.erase(it);
    }
  } release{*this, encodingKey, encoding};
  std::lock_guard encodingLock(*encoding);
  if (spp && fromCache(*spp)) return res;
  auto live = latest();
  if (!live)
    throw ApiError(404, "no_image",
                   wantDenoised ? "no denoised image of this job yet (variant=raw has the latest raw one)"
                                : "no pass of this job has finished yet");
  if (!fromCache(live->spp)) {
    auto bytes = std::make_shared<const std::string>(encodeImage(*live->image, exr ? ImageFormat::Exr : ImageFormat::Png));
    std::lock_guard lock(cacheMutex_);
    if (encoded_.size() > 64) encoded_.clear();  // bounded: a cache, not a store
    encoded_[key] = {live->spp, bytes};
    res.shared_body = std::move(bytes);
    res.headers.emplace_back("X-Lucent-Spp", std::to_string(live->spp));
  }
  return res;
}

HttpResponse Routes::events(const std::string& id) {
  if (!isJobId(id)) throw ApiError(404, "not_found", "no job with this id");
  if (streams_->fetch_add(1) >= options_.max_streams) {
    streams_->fetch_sub(1);
    throw ApiError(503, "too_many_streams", "too many open event streams").withRetryAfter(2);
  }
  metrics_.sseOpened();
  auto stream = std::make_shared<JobEventStream>(streams_, metrics_, options_.heartbeat);
  // Subscribe before reading the state, so nothing published in between is lost (duplicates are
  // harmless: every event carries the full current state).
  std::weak_ptr<JobEventStream> weak = stream;
  stream->attach(service_.queue().subscribe(id, [weak](const JobEvent& e) {
    if (auto s = weak.lock()) s->push(e.type, e.data);
  }));
  auto rec = service_.queue().get(id);
  if (!rec) throw ApiError(404, "not_found", "no job with this id");  // stream's destructor releases the slot
  json rep = parseOr(rec->report, json::object());
  if (!rep.is_object()) rep = json::object();
  rep["state"] = std::string(stateName(rec->state));
  stream->push("progress", rep.dump(-1, ' ', false, json::error_handler_t::replace));
  if (auto live = service_.queue().latestImage(id))
    stream->push("image", json{{"spp", live->spp}, {"url", "/v1/jobs/" + id + "/image?format=png&spp=" +
                                                               std::to_string(live->spp)}}.dump());
  if (denoises(*rec))
    if (auto live = service_.queue().latestDenoisedImageSpp(id))
      stream->push("image", json{{"spp", *live},
                                 {"url", "/v1/jobs/" + id + "/image?format=png&variant=denoised&spp=" + std::to_string(*live)},
                                 {"variant", "denoised"}}.dump());
  if (isTerminal(rec->state)) {
    if (store_.hasImage(id, false))
      stream->push("image", json{{"spp", reportSpp(*rec)}, {"url", "/v1/jobs/" + id + "/image?format=png"}}.dump());
    stream->push(std::string(stateName(rec->state)), finalEventData(*rec));
  }
  HttpResponse res;
  res.content_type = "text/event-stream";
  res.headers.emplace_back("Cache-Control", "no-store");
  res.headers.emplace_back("X-Accel-Buffering", "no");
  res.stream = stream;
  return res;
}

HttpResponse Routes::convergence(const std::string& id) {
  JobRecord r = mustGet(id);
  json a = parseOr(r.convergence, json::array());
  return jsonResponse(200, a.is_array() ? a.dump() : "[]");
}

HttpResponse Routes::validate(const HttpRequest& req) { return jsonResponse(200, service_.probe(req.body)); }

HttpResponse Routes::metrics() {
  HttpResponse r;
  r.content_type = "text/plain; version=0.0.4";
  r.body = metrics_.render(service_.queue().countByState(), service_.queue().queuedCount());
  std::ostringstream o;
  if (options_.storage) options_.storage->renderMetrics(o);
  const std::vector<std::string> remote = remoteStorage();
  o << "# HELP lucent_farm_storage_failing_workers Workers of the shared queue whose storage (spool) fails.\n"
       "# TYPE lucent_farm_storage_failing_workers gauge\nlucent_farm_storage_failing_workers "
    << remote.size() << "\n";
  r.body += o.str();
  renderBlobMetrics(r.body);
  return r;
}

std::vector<std::string> Routes::remoteStorage() const {
  try {
    return service_.queue().remoteStorageFailures();
  } catch (const std::exception&) {
    return {};  // the queue's own health is not storage's: it answers 503 on its routes
  }
}

HttpResponse Routes::health() const {
  HttpResponse r;
  const std::vector<std::string> remote = remoteStorage();
  const bool local = !options_.storage || options_.storage->ok();
  if (local && remote.empty()) {
    r.body = R"({"status":"ok"})";
    return r;
  }
  // 503 while storage fails: compose's `curl -f` health check and load balancers see it; the body
  // says which area, with which code, since when (and which of the farm's workers report a failure).
  r.status = 503;
  json body = options_.storage ? json::parse(options_.storage->healthJson()) : json::object();
  body["status"] = "storage_failing";
  if (!body.contains("storage")) body["storage"] = json::array();
  if (!remote.empty()) body["workers"] = remote;
  r.body = body.dump(-1, ' ', false, json::error_handler_t::replace);
  return r;
}

}  // namespace lucent::server
