// The blob routes of issue 26 (PUT/GET/HEAD /v1/blobs/{sha256}, POST /v1/blobs/missing) and the
// one-request GLB job (POST /v1/jobs with Content-Type model/gltf-binary). Bodies of both are streamed
// into the blob store as they arrive (HttpRequest::read_body): never whole in memory.
#include <cctype>
#include <cerrno>
#include <cstdlib>
#include <exception>
#include <nlohmann/json.hpp>
#include <set>
#include <sstream>

#include "renderer/core/Error.h"
#include "renderer/core/Limits.h"
#include "renderer/scene/SceneParser.h"
#include "server/assets/BlobStore.h"
#include "server/http/Routes.h"

namespace lucent::server {
using nlohmann::json;

namespace {

constexpr std::size_t kMaxMissingQuery = 10000;  // digests in one POST /v1/blobs/missing

std::string lowerCase(std::string s) {
  for (char& c : s) c = static_cast<char>(std::tolower(static_cast<unsigned char>(c)));
  return s;
}

// The media type of a Content-Type value, lower case, without its parameters.
std::string mediaType(const std::string& value) {
  std::string t = lowerCase(value.substr(0, value.find(';')));
  while (!t.empty() && (t.back() == ' ' || t.back() == '\t')) t.pop_back();
  while (!t.empty() && (t.front() == ' ' || t.front() == '\t')) t.erase(0, 1);
  return t;
}

bool isGlbSubmission(const HttpRequest& req) {
  return req.method == "POST" && req.path == "/v1/jobs" && mediaType(req.header("content-type")) == "model/gltf-binary";
}

std::optional<std::string> blobDigestOfPath(const std::string& path) {
  static constexpr std::string_view prefix = "/v1/blobs/";
  if (path.rfind(prefix, 0) != 0) return std::nullopt;
  std::string rest = path.substr(prefix.size());
  if (rest.empty() || rest.find('/') != std::string::npos) return std::nullopt;
  return rest;
}

// Content-Length as a number; nullopt when absent, or when the body is chunked (no length up front).
// A value that is not a number is `bad`.
std::optional<std::uint64_t> declaredLength(const HttpRequest& req, bool& bad) {
  bad = false;
  if (!req.header("transfer-encoding").empty()) return std::nullopt;
  const std::string cl = req.header("content-length");
  if (cl.empty()) return std::nullopt;
  char* end = nullptr;
  errno = 0;
  const unsigned long long n = std::strtoull(cl.c_str(), &end, 10);
  if (errno != 0 || end == cl.c_str() || *end != '\0' || cl[0] == '-') {
    bad = true;
    return std::nullopt;
  }
  return n;
}

HttpResponse closing(HttpResponse r) {
  r.close = true;  // the body stays unread: this connection cannot carry another request
  return r;
}

ApiError badDigest(const std::string& digest) {
  std::string shown = digest.size() > 80 ? digest.substr(0, 80) + "..." : digest;
  return ApiError(400, "bad_digest", "'" + shown + "' is not a SHA-256 digest (64 lowercase hex digits)");
}

// Store failures as the API's errors.
[[noreturn]] void rethrowAsApi(std::exception_ptr e) {
  try {
    std::rethrow_exception(e);
  } catch (const StorageFull& f) {
    throw ApiError(507, "insufficient_storage", f.what());
  } catch (const BlobTooLarge& t) {
    throw ApiError(413, "too_large", t.what());
  } catch (const DigestMismatch& m) {
    throw ApiError(422, "digest_mismatch", m.what());
  }
}

// Reads the request's body into the upload. Throws ApiError (the store's failures, or a body that ended
// before its end: 400 body_incomplete).
void readInto(const HttpRequest& req, BlobStore::Upload& upload) {
  std::exception_ptr failure;
  const bool complete = req.readBody([&](const char* p, std::size_t n) {
    try {
      upload.write(p, n);
      return true;
    } catch (...) {
      failure = std::current_exception();  // not through the transport's frames: stop it, rethrow here
      return false;
    }
  });
  if (failure) rethrowAsApi(failure);
  if (!complete) throw ApiError(400, "body_incomplete", "the body ended before its end (connection closed or too slow)");
}

BlobStore::Result commit(BlobStore::Upload& upload) {
  try {
    return upload.commit();
  } catch (const std::exception&) {
    rethrowAsApi(std::current_exception());
  }
}

// A query value as an integer in [lo, hi] (400 at /name otherwise).
int queryInt(const HttpRequest& req, const char* name, long lo, long hi) {
  const std::string text = req.param(name);
  char* end = nullptr;
  errno = 0;
  const long v = std::strtol(text.c_str(), &end, 10);
  if (text.empty() || errno != 0 || *end != '\0' || v < lo || v > hi)
    throw ApiError(400, "bad_request",
                   std::string(name) + " must be an integer in [" + std::to_string(lo) + ", " + std::to_string(hi) + "]",
                   "/" + std::string(name));
  return static_cast<int>(v);
}

// The query of a GLB job (400 at /<name> for a bad value, an unknown name).
GlbJobSettings glbSettings(const HttpRequest& req, const ParseLimits& lim) {
  static const std::set<std::string> kParams = {"width", "height", "spp", "seconds", "mode", "priority", "access_token"};
  for (const auto& [k, v] : req.query)
    if (!kParams.count(k))
      throw ApiError(400, "bad_request",
                     "unknown query parameter '" + k + "' (valid: width, height, spp, seconds, mode, priority)",
                     "/" + k);
  GlbJobSettings s;
  if (req.query.count("width")) s.width = queryInt(req, "width", 1, lim.max_dimension);
  if (req.query.count("height")) s.height = queryInt(req, "height", 1, lim.max_dimension);
  if (std::int64_t(s.width) * s.height > lim.max_pixels)
    throw ApiError(413, "too_large",
                   "width x height = " + std::to_string(std::int64_t(s.width) * s.height) + " pixels; the limit is " +
                       std::to_string(lim.max_pixels),
                   std::string("/width"));
  if (req.query.count("spp")) s.spp = queryInt(req, "spp", 1, lim.max_spp);
  if (req.query.count("seconds")) {
    const std::string text = req.param("seconds");
    char* end = nullptr;
    const double v = std::strtod(text.c_str(), &end);
    if (text.empty() || *end != '\0' || !(v > 0.0) || v > limits::kMaxSeconds)
      throw ApiError(400, "bad_request",
                     "seconds must be a number in (0, " + std::to_string(int(limits::kMaxSeconds)) + "]",
                     std::string("/seconds"));
    s.seconds = v;
  }
  if (req.query.count("mode")) {
    try {
      s.mode = std::string(renderModeName(parseRenderMode(req.param("mode"))));
    } catch (const SceneError& e) {
      throw ApiError(400, "bad_request", e.what(), std::string("/mode"));
    }
  }
  return s;
}

}  // namespace

bool Routes::streamsBody(const HttpRequest& req) const {
  if (isGlbSubmission(req)) return true;
  const Route* r = req.method == "PUT" ? find(req.method, req.path) : nullptr;
  return r && r->spec.operation == "putBlob";
}

std::uint64_t Routes::bodyLimit(const HttpRequest& req) const {
  if (!streamsBody(req)) return maxBody();
  BlobStore* blobs = service_.blobs();
  return blobs ? blobs->options().max_blob_bytes : maxBody();
}

std::uint64_t Routes::largestBody() const {
  BlobStore* blobs = service_.blobs();
  return std::max<std::uint64_t>(maxBody(), blobs ? blobs->options().max_blob_bytes : 0);
}

std::optional<HttpResponse> Routes::blobPrecheck(const HttpRequest& req) const {
  BlobStore* blobs = service_.blobs();
  if (!blobs) return closing(error(ApiError(404, "not_found", "this server has no blob store")));
  const std::uint64_t limit = blobs->options().max_blob_bytes;
  std::optional<std::string> digest;
  if (req.method == "PUT") {
    digest = blobDigestOfPath(req.path);
    if (!digest || !isBlobDigest(*digest)) return closing(error(badDigest(digest.value_or(""))));
  }
  if (!digest) {
    // A GLB job: its query first, so that a bad value is answered before any byte of the body.
    try {
      glbSettings(req, service_.limits().parse);
    } catch (const ApiError& e) {
      return closing(error(e));
    }
  }
  bool bad = false;
  const std::optional<std::uint64_t> length = declaredLength(req, bad);
  if (bad) return closing(error(ApiError(400, "bad_request", "Content-Length is not a number")));
  if (digest && !length)
    return closing(error(ApiError(411, "length_required", "a blob upload needs its Content-Length (no chunked body)")));
  if (length && *length > limit)
    return closing(error(ApiError(413, "too_large", "the body has " + std::to_string(*length) +
                                                         " bytes; the blob limit is " + std::to_string(limit))));
  if (digest) {
    if (const auto have = blobs->size(*digest)) {
      if (*have != *length)
        return closing(error(ApiError(422, "digest_mismatch", "the blob with this digest has " + std::to_string(*have) +
                                                                  " bytes, the body " + std::to_string(*length))));
      return std::nullopt;  // already stored: read and dropped
    }
  }
  const std::uint64_t quota = blobs->options().max_store_bytes;
  if (quota > 0 && length && blobs->bytes() + blobs->reserved() + *length > quota) {
    blobs->countQuotaRefusal();
    return closing(error(ApiError(507, "insufficient_storage",
                                  "the blob store holds " + std::to_string(blobs->bytes()) + " of its " +
                                      std::to_string(quota) + " bytes; " + std::to_string(*length) +
                                      " more do not fit")));
  }
  return std::nullopt;
}

// Routes::handle ran blobPrecheck (digest, length, quota) before this.
HttpResponse Routes::putBlob(const HttpRequest& req, const std::string& digest) {
  BlobStore& blobs = *service_.blobs();
  bool bad = false;
  const std::optional<std::uint64_t> length = declaredLength(req, bad);
  std::unique_ptr<BlobStore::Upload> upload;
  try {
    upload = blobs.begin(digest, length);
  } catch (const std::exception&) {
    rethrowAsApi(std::current_exception());  // begin() checks what blobPrecheck did, under the store's lock
  }
  readInto(req, *upload);
  const BlobStore::Result r = commit(*upload);
  const bool created = r.outcome == BlobStore::Outcome::Stored;
  HttpResponse res;
  res.status = created ? 201 : 200;
  res.body = json{{"sha256", r.digest}, {"size", r.size}, {"stored", created}}.dump();
  if (created) res.headers.emplace_back("Location", "/v1/blobs/" + r.digest);
  return res;
}

HttpResponse Routes::getBlob(const HttpRequest& req, const std::string& digest) {
  BlobStore* blobs = service_.blobs();
  if (!blobs) throw ApiError(404, "not_found", "this server has no blob store");
  if (!isBlobDigest(digest)) throw badDigest(digest);
  const auto path = blobs->path(digest);
  if (!path) throw ApiError(404, "not_found", "no blob with this digest is stored");
  // A download is a use (its age for the garbage collection starts again); a HEAD only looks.
  if (req.method == "GET") blobs->touch(digest);
  HttpResponse res;
  res.content_type = "application/octet-stream";
  res.headers.emplace_back("ETag", "\"" + digest + "\"");
  // The bytes of a digest never change.
  res.headers.emplace_back("Cache-Control", "private, max-age=31536000, immutable");
  if (blobs->size(digest).value_or(0) == 0) return res;  // the empty blob (StoredFile opens no empty file)
  res.file = StoredFile::open(*path);
  if (!res.file) throw ApiError(404, "not_found", "no blob with this digest is stored");  // collected meanwhile
  return res;
}

HttpResponse Routes::missingBlobs(const HttpRequest& req) {
  BlobStore* blobs = service_.blobs();
  if (!blobs) throw ApiError(404, "not_found", "this server has no blob store");
  const int maxDepth = service_.limits().parse.max_depth_json;
  if (jsonNestingDepth(req.body, maxDepth) > maxDepth)
    throw ApiError(400, "malformed", "JSON nesting deeper than " + std::to_string(maxDepth), std::string());
  const json doc = json::parse(req.body, nullptr, /*allow_exceptions=*/false);
  if (doc.is_discarded()) throw ApiError(400, "malformed", "the body is not JSON", std::string());
  if (!doc.is_object() || !doc.contains("blobs") || !doc["blobs"].is_array())
    throw ApiError(400, "bad_request", "the body must be {\"blobs\": [\"<sha256>\", ...]}", std::string("/blobs"));
  for (const auto& [k, v] : doc.items())
    if (k != "blobs") throw ApiError(400, "bad_request", "unknown field '" + k + "' (valid: blobs)", "/" + k);
  const json& list = doc["blobs"];
  if (list.size() > kMaxMissingQuery)
    throw ApiError(413, "too_large",
                   std::to_string(list.size()) + " digests; at most " + std::to_string(kMaxMissingQuery) + " a request",
                   std::string("/blobs"));
  std::vector<std::string> digests;
  digests.reserve(list.size());
  for (std::size_t i = 0; i < list.size(); ++i) {
    const std::string pointer = "/blobs/" + std::to_string(i);
    if (!list[i].is_string()) throw ApiError(400, "bad_digest", "a digest is a string", pointer);
    const std::string& d = list[i].get_ref<const std::string&>();
    if (!isBlobDigest(d)) {
      ApiError e = badDigest(d);
      throw ApiError(400, "bad_digest", e.what(), pointer);
    }
    digests.push_back(d);
  }
  HttpResponse res;
  res.body = json{{"missing", blobs->missing(digests)}}.dump();
  return res;
}

// Routes::handle ran blobPrecheck (length, quota) before this.
HttpResponse Routes::submitGlb(const HttpRequest& req, std::optional<int> priority) {
  const GlbJobSettings s = glbSettings(req, service_.limits().parse);
  BlobStore& blobs = *service_.blobs();
  bool bad = false;
  const std::optional<std::uint64_t> length = declaredLength(req, bad);
  std::unique_ptr<BlobStore::Upload> upload;
  try {
    upload = blobs.begin(std::nullopt, length);
  } catch (const std::exception&) {
    rethrowAsApi(std::current_exception());
  }
  readInto(req, *upload);
  const BlobStore::Result blob = commit(*upload);
  upload.reset();
  JobRecord r = service_.submitGlb(blob.digest, s, priority);
  metrics_.countTransition(JobState::Queued);
  log_.log(LogLevel::Info, "job", {{"id", r.id}, {"state", "queued"}, {"mode", r.mode}, {"glb", blob.digest}},
           {{"priority", r.priority}, {"bytes", double(blob.size)}});
  HttpResponse res;
  res.status = 202;
  res.body = json{{"id", r.id}, {"state", "queued"}}.dump();
  res.headers.emplace_back("Location", "/v1/jobs/" + r.id);
  return res;
}

void Routes::renderBlobMetrics(std::string& out) const {
  BlobStore* blobs = service_.blobs();
  if (!blobs) return;
  const BlobStoreStats& s = blobs->stats();
  std::ostringstream o;
  o << "# HELP lucent_blob_bytes_received_total Bytes of blob uploads received (PUT /v1/blobs, GLB jobs).\n"
       "# TYPE lucent_blob_bytes_received_total counter\n"
    << "lucent_blob_bytes_received_total " << s.bytes_received.load() << "\n"
    << "# HELP lucent_blobs_stored Blobs in the store.\n# TYPE lucent_blobs_stored gauge\n"
    << "lucent_blobs_stored " << blobs->count() << "\n"
    << "# HELP lucent_blob_store_bytes Bytes of the blobs in the store.\n# TYPE lucent_blob_store_bytes gauge\n"
    << "lucent_blob_store_bytes " << blobs->bytes() << "\n"
    << "# HELP lucent_blob_uploads_total Blob uploads by outcome.\n# TYPE lucent_blob_uploads_total counter\n"
    << "lucent_blob_uploads_total{outcome=\"stored\"} " << s.stored.load() << "\n"
    << "lucent_blob_uploads_total{outcome=\"already_stored\"} " << s.already_stored.load() << "\n"
    << "lucent_blob_uploads_total{outcome=\"digest_mismatch\"} " << s.mismatches.load() << "\n"
    << "lucent_blob_uploads_total{outcome=\"over_quota\"} " << s.quota_refusals.load() << "\n"
    << "lucent_blob_uploads_total{outcome=\"write_failed\"} " << s.write_failures.load() << "\n"
    << "# HELP lucent_blob_write_failures_total Writes, fsyncs and renames of the blob store the disk refused.\n"
       "# TYPE lucent_blob_write_failures_total counter\n"
    << "lucent_blob_write_failures_total " << s.write_failures.load() << "\n"
    << "# HELP lucent_blobs_collected_total Blobs removed by the garbage collection.\n"
       "# TYPE lucent_blobs_collected_total counter\n"
    << "lucent_blobs_collected_total " << s.collected.load() << "\n";
  out += o.str();
}

}  // namespace lucent::server
