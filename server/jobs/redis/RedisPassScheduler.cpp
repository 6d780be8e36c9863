#include "server/jobs/redis/RedisPassScheduler.h"

#include "server/jobs/ReportFormat.h"
#include "server/jobs/redis/RedisDenoise.h"
#include "server/jobs/redis/RedisScripts.h"

#include "renderer/render/AdaptiveSampling.h"
#include "renderer/render/Eta.h"

#include <nlohmann/json.hpp>

#include <algorithm>
#include <bit>
#include <cmath>
#include <cstring>
#include <limits>
#include <filesystem>
#include <random>

#include <zlib.h>

namespace lucent::server {

using redis::Args;
using redis::RedisClient;
using redis::RedisError;
using redis::Reply;

namespace {

using namespace redis_scripts;

double toDouble(const std::string& s, double fallback = 0) {
  if (s.empty()) return fallback;
  try {
    std::size_t used = 0;
    const double v = std::stod(s, &used);
    return used == s.size() ? v : fallback;
  } catch (const std::exception&) {
    return fallback;
  }
}

long long toInt(const std::string& s, long long fallback = 0) {
  if (s.empty()) return fallback;
  try {
    std::size_t used = 0;
    const long long v = std::stoll(s, &used);
    return used == s.size() ? v : fallback;
  } catch (const std::exception&) {
    return fallback;
  }
}

std::string fmt(double v) {
  char buf[64];
  std::snprintf(buf, sizeof buf, "%.17g", v);
  return buf;
}

std::string newJobId() {
  // 64 random bits from the OS: ids are unguessable (a job URL is a capability for its image).
  std::random_device rd;
  const std::uint64_t v = (std::uint64_t(rd()) << 32) ^ std::uint64_t(rd());
  char buf[17];
  std::snprintf(buf, sizeof buf, "%016llx", static_cast<unsigned long long>(v));
  return buf;
}

// An adaptive job's mean spp and converged share into its status document (its progress and the API's
// "adaptive" object) and, when given, a convergence point: what the merge and a preview both report.
void putAdaptive(nlohmann::json& report, nlohmann::json* point, const AdaptiveStats& a) {
  report["progress"]["mean_spp"] = a.mean_spp;
  report["progress"]["converged"] = a.converged;
  if (report.contains("adaptive") && report["adaptive"].is_object()) {
    report["adaptive"]["mean_spp"] = a.mean_spp;
    report["adaptive"]["converged"] = a.converged;
  }
  if (point) (*point)["mean_spp"] = a.mean_spp, (*point)["converged"] = a.converged;
}

double redisTime(RedisClient& c) {
  const Reply t = c.command({"TIME"});
  return double(t[0].asInteger()) + double(t[1].asInteger()) / 1e6;
}

// The stop settings of a scene, read without materialising its (possibly huge) geometry.
struct StopSettings {
  std::uint64_t spp = 64;
  std::optional<double> seconds;
  std::optional<double> target_error;
  int width = 256, height = 256;  // SceneDesc's defaults
  bool trace = true;              // a trace mode (path, whitted): tiles render on their own
  bool adaptive = false;          // render.adaptive on (not false) in a mode other than raster
};

StopSettings stopSettings(const std::string& scene) {
  StopSettings s;
  // Drop everything but "render" and "film" while parsing: meshes can be megabytes of numbers.
  const nlohmann::json::parser_callback_t keepRender = [](int depth, nlohmann::json::parse_event_t ev,
                                                          nlohmann::json& parsed) {
    if (depth == 1 && ev == nlohmann::json::parse_event_t::key) return parsed == "render" || parsed == "film";
    return true;
  };
  const nlohmann::json doc = nlohmann::json::parse(scene, keepRender, /*allow_exceptions=*/false);
  if (!doc.is_object()) return s;
  if (doc.contains("film") && doc["film"].is_object()) {
    const auto& f = doc["film"];
    if (f.contains("width") && f["width"].is_number_integer()) s.width = f["width"].get<int>();
    if (f.contains("height") && f["height"].is_number_integer()) s.height = f["height"].get<int>();
  }
  if (!doc.contains("render") || !doc["render"].is_object()) return s;
  const auto& r = doc["render"];
  if (r.contains("mode")) s.trace = r["mode"] == "path" || r["mode"] == "whitted";
  if (r.contains("spp") && r["spp"].is_number() && r["spp"].get<double>() >= 1)
    s.spp = std::uint64_t(r["spp"].get<double>());
  if (r.contains("seconds") && r["seconds"].is_number()) s.seconds = r["seconds"].get<double>();
  if (r.contains("target_error") && r["target_error"].is_number()) s.target_error = r["target_error"].get<double>();
  s.adaptive = r.contains("adaptive") && !(r["adaptive"].is_boolean() && !r["adaptive"].get<bool>()) &&
               r.value("mode", std::string("path")) != "raster";
  return s;
}

// The error estimate of a tiled job's frame at `spp`: CONTRACT §4's mean over pixels, taken over the
// tiles' own estimates weighted by their pixels (each tile's film estimates its pixels' mean); summed in
// tile order, so the same on any number of workers.
double frameError(RedisClient& c, const std::string& est_key, std::uint64_t spp, int tiles) {
  Args a{"HMGET", est_key};
  for (int t = 0; t < tiles; ++t) a.push_back(std::to_string(spp) + ":" + std::to_string(t));
  const Reply r = c.command(a);
  double acc = 0, pixels = 0;
  for (std::size_t t = 0; t < r.size(); ++t) {
    if (r[t].isNil()) return std::numeric_limits<double>::infinity();
    const std::string& v = r[t].str;
    const auto sp = v.find(' ');
    if (sp == std::string::npos || v.compare(0, sp, "inf") == 0) return std::numeric_limits<double>::infinity();
    const double px = toDouble(v.substr(sp + 1));
    acc += toDouble(v.substr(0, sp)) * px;
    pixels += px;
  }
  return pixels > 0 ? std::sqrt(acc / pixels) : std::numeric_limits<double>::infinity();
}

// Runs a commit script with the counters appended as name/value pairs (non-zero ones only).
CommitResult evalCommit(RedisClient& c, const std::string& script, Args argv, const Counters& counters) {
  for (int i = 0; i < Counters::kCount; ++i) {
    if (counters.v[i] == 0) continue;
    argv.emplace_back(Counters::name(i));
    argv.push_back(std::to_string(counters.v[i]));
  }
  const std::string r = c.eval(script, {}, argv).asString();
  if (r == "ok") return CommitResult::Committed;
  if (r == "duplicate") return CommitResult::Duplicate;
  if (r == "dropped") return CommitResult::Dropped;
  return CommitResult::Stale;
}

bool isNoGroup(const RedisError& e) { return std::string_view(e.what()).find("NOGROUP") != std::string_view::npos; }

}  // namespace

std::string RedisPassScheduler::luaScript(const char* body) { return script(body); }

JobRecord recordFromHash(const std::map<std::string, std::string>& h) {
  auto get = [&](const char* k) -> std::string {
    const auto it = h.find(k);
    return it == h.end() ? std::string() : it->second;
  };
  JobRecord r;
  r.id = get("id");
  const auto st = parseState(get("state"));
  if (r.id.empty() || !st) throw RedisError("redis: malformed job record '" + r.id + "'");
  r.state = *st;
  r.priority = int(toInt(get("priority")));
  r.scene = get("scene");
  r.mode = get("mode");
  r.report = get("report");
  r.convergence = get("convergence");
  if (r.convergence.empty()) r.convergence = "[]";
  r.error = get("error");
  r.created = toDouble(get("created"));
  r.started = toDouble(get("started"));
  r.finished = toDouble(get("finished"));
  r.attempts = int(toInt(get("attempts")));
  r.cancel_requested = get("cancel") == "1";
  r.error_code = get("error_code");
  r.retries = int(toInt(get("retries")));
  return r;
}

RedisPassScheduler::RedisPassScheduler(RedisQueueOptions options) : options_(std::move(options)) {
  if (options_.min_priority > options_.max_priority) std::swap(options_.min_priority, options_.max_priority);
  if (options_.max_priority - options_.min_priority > 64)
    throw std::invalid_argument("redis queue: at most 65 priority levels");
  options_.max_deliveries = std::max(1, options_.max_deliveries);
  options_.ranges_per_job = std::max(1, options_.ranges_per_job);
  options_.min_range_spp = std::max(1, options_.min_range_spp);
  options_.open_range_spp = std::max(1, options_.open_range_spp);
  options_.open_window = std::max(1, options_.open_window);
  options_.tile_px = std::max(16, options_.tile_px);
  if (options_.heartbeat.count() <= 0)
    options_.heartbeat = std::max(std::chrono::milliseconds(20), options_.visibility_timeout / 4);
}

std::string RedisPassScheduler::bandOf(int priority) const {
  return std::to_string(std::clamp(priority, options_.min_priority, options_.max_priority));
}

std::vector<std::string> RedisPassScheduler::bandsHighFirst() const {
  std::vector<std::string> b;
  for (int p = options_.max_priority; p >= options_.min_priority; --p) b.push_back(std::to_string(p));
  return b;
}

void RedisPassScheduler::ensureGroups(RedisClient& c) {
  for (const auto& band : bandsHighFirst()) {
    try {
      c.command({"XGROUP", "CREATE", streamKey(band), kGroup, "0", "MKSTREAM"});
    } catch (const RedisError& e) {
      if (std::string_view(e.what()).find("BUSYGROUP") == std::string_view::npos) throw;
    }
  }
}

// ---------------------------------------------------------------------------------------------------
// API side

JobRecord RedisPassScheduler::submit(RedisClient& c, const std::string& scene, int priority, const std::string& mode,
                                     const std::string& initial_report) {
  const StopSettings stop = stopSettings(scene);
  const std::uint64_t target = std::max<std::uint64_t>(1, stop.spp);
  const std::uint64_t even = (target + options_.ranges_per_job - 1) / options_.ranges_per_job;
  // The split depends only on the job and the options, never on timing: the same job is cut into the
  // same ranges on 1 or N workers, so their in-order merge gives the same bits.
  // Powers of two: each range after the first then lies inside one octave of sample indices, so its
  // film carries no octave state of its own (Film::serialize: 33 bytes per pixel) and merging it in range
  // order continues the error estimate exactly (Film::merge).
  const std::uint64_t floor_spp = std::min<std::uint64_t>(target, std::uint64_t(options_.min_range_spp));
  std::uint64_t range = std::min(std::bit_ceil(std::max(even, floor_spp)), target), window = 0;
  if (stop.seconds || stop.target_error) {
    // Open-ended: small ranges so the stop condition is checked often, issued a window at a time.
    range = std::min<std::uint64_t>(std::max(even, floor_spp), options_.open_range_spp);
    window = options_.open_window;
  } else {
    window = (target + range - 1) / range;  // every range at once: strict FIFO within a priority
  }
  // Adaptive sampling decides at every test point which pixels sample on, from the film of all the
  // samples before it and, at a tile's border, from its neighbours' tests. Ranges rendered in parallel
  // into fresh films cannot see that film, so an adaptive job runs unsplit: one range [0, spp) on one
  // worker, whose session applies every test to the whole frame (the same bits as lucent render and the
  // embedded queue). Open-ended jobs have no last sample to make one range of: refused at submit.
  if (stop.adaptive) {
    if (stop.seconds || stop.target_error)
      throw QueueRefused(stop.seconds ? "/render/seconds" : "/render/target_error",
                         "the Redis farm runs adaptive sampling (render.adaptive) only on jobs that stop at spp: "
                         "drop render.seconds/render.target_error or render.adaptive");
    range = target;
    window = 1;
  }
  // Tiles x ranges for a frame of more than one tile (a smaller job is one tile: the whole-frame ranges
  // above, which merge in parallel). Like the ranges, the grid depends only on the job and the options.
  int tiles = 0;
  const TileGrid grid{stop.width, stop.height, options_.tile_px};
  if (!options_.spool.empty() && !stop.seconds && !stop.target_error && !stop.adaptive && stop.trace &&
      stop.width > 0 && stop.height > 0 && grid.count() > 1)
    tiles = grid.count();
  const double created = unixNow();
  for (int attempt = 0; attempt < 4; ++attempt) {
    const std::string id = newJobId();
    const Reply r = c.eval(kSubmit, {},
                           {options_.prefix, std::to_string(options_.events_maxlen), id,
                            std::to_string(options_.max_queued), std::to_string(priority), bandOf(priority), scene,
                            mode, initial_report, fmt(created), std::to_string(target), std::to_string(range),
                            std::to_string(window), stop.seconds ? fmt(*stop.seconds) : "",
                            stop.target_error ? fmt(*stop.target_error) : "", std::to_string(tiles),
                            std::to_string(grid.tile), std::to_string(grid.width), std::to_string(grid.height)});
    const std::string& s = r.asString();
    if (s == "full") throw QueueFull(options_.max_queued);
    if (s == "exists") continue;  // 64-bit collision: astronomically rare, but never overwrite a job
    JobRecord rec;
    rec.id = id;
    rec.state = JobState::Queued;
    rec.priority = priority;
    rec.scene = scene;
    rec.mode = mode;
    rec.report = initial_report;
    rec.convergence = "[]";
    rec.created = created;
    return rec;
  }
  throw RedisError("redis: could not allocate a unique job id");
}

std::optional<JobRecord> RedisPassScheduler::get(RedisClient& c, const std::string& id, bool with_scene) {
  if (!with_scene) {
    static const std::vector<std::string> fields = {"id",      "state",   "priority", "mode",     "report",
                                                    "convergence", "error", "created", "started", "finished",
                                                    "attempts", "cancel", "error_code", "retries"};
    Args a{"HMGET", jobKey(id)};
    a.insert(a.end(), fields.begin(), fields.end());
    const Reply r = c.command(a);
    std::map<std::string, std::string> h;
    for (std::size_t i = 0; i < fields.size(); ++i)
      if (!r[i].isNil()) h[fields[i]] = r[i].asString();
    if (h.empty()) return std::nullopt;
    return recordFromHash(h);
  }
  const auto h = c.command({"HGETALL", jobKey(id)}).asMap();
  if (h.empty()) return std::nullopt;
  return recordFromHash(h);
}

std::vector<JobRecord> RedisPassScheduler::list(RedisClient& c, std::size_t limit, const std::string& before) {
  std::vector<JobRecord> out;
  if (limit == 0) return out;
  static const std::vector<std::string> fields = {"id",      "state",    "priority", "mode",     "report",
                                                  "convergence", "error", "created",  "started", "finished",
                                                  "attempts", "cancel", "error_code", "retries"};
  // The zset's score is the submission sequence: a cursor is "scores below the cursor job's".
  std::string below = "+inf";
  if (!before.empty()) {
    const Reply score = c.command({"ZSCORE", options_.prefix + "jobs", before});
    if (score.isNil()) throw UnknownCursor();
    below = "(" + score.asString();
  }
  const Reply ids = c.command({"ZREVRANGEBYSCORE", options_.prefix + "jobs", below, "-inf", "LIMIT", "0",
                               std::to_string(limit)});
  // One round trip for every record (without the scene, which can be large).
  std::vector<Args> reads;
  for (const auto& id : ids.asArray()) {
    Args a{"HMGET", jobKey(id.asString())};
    a.insert(a.end(), fields.begin(), fields.end());
    reads.push_back(std::move(a));
  }
  for (const auto& r : c.pipeline(reads)) {
    if (r.type == Reply::Type::Error) throw RedisError("redis: " + r.str);
    std::map<std::string, std::string> h;
    for (std::size_t i = 0; i < fields.size() && i < r.size(); ++i)
      if (!r[i].isNil()) h[fields[i]] = r[i].asString();
    if (!h.empty()) out.push_back(recordFromHash(h));
  }
  return out;
}

std::optional<JobRecord> RedisPassScheduler::cancel(RedisClient& c, const std::string& id) {
  const Reply r = c.eval(kCancel, {}, {options_.prefix, std::to_string(options_.events_maxlen), id});
  if (r.asString() == "unknown") return std::nullopt;
  return get(c, id, false);
}

std::size_t RedisPassScheduler::queuedCount(RedisClient& c) {
  return std::size_t(c.command({"ZCARD", options_.prefix + "queued"}).asInteger());
}

std::map<JobState, std::size_t> RedisPassScheduler::countByState(RedisClient& c) {
  const auto replies = c.pipeline({{"ZCARD", options_.prefix + "queued"},
                                   {"ZCARD", options_.prefix + "running"},
                                   {"HGETALL", options_.prefix + "nstate"}});
  std::map<JobState, std::size_t> m{{JobState::Queued, 0}, {JobState::Running, 0}, {JobState::Done, 0},
                                    {JobState::Failed, 0}, {JobState::Cancelled, 0}};
  for (const auto& r : replies)
    if (r.type == Reply::Type::Error) throw RedisError("redis: " + r.str);
  m[JobState::Queued] = std::size_t(replies[0].asInteger());
  m[JobState::Running] = std::size_t(replies[1].asInteger());
  for (const auto& [name, n] : replies[2].asMap())
    if (const auto st = parseState(name)) m[*st] = std::size_t(toInt(n));
  return m;
}

std::string RedisPassScheduler::encodeLiveImage(const Image& image) {
  std::string out = "LIMG";
  const std::uint32_t w = std::uint32_t(image.width), h = std::uint32_t(image.height);
  out.append(reinterpret_cast<const char*>(&w), 4);
  out.append(reinterpret_cast<const char*>(&h), 4);
  out.append(reinterpret_cast<const char*>(image.rgb.data()), image.rgb.size() * sizeof(float));
  return out;
}

Image RedisPassScheduler::decodeLiveImage(const std::string& bytes) {
  if (bytes.size() < 12 || bytes.compare(0, 4, "LIMG") != 0) throw RedisError("redis: malformed live image");
  std::uint32_t w = 0, h = 0;
  std::memcpy(&w, bytes.data() + 4, 4);
  std::memcpy(&h, bytes.data() + 8, 4);
  const std::size_t n = std::size_t(w) * h * 3;
  if (w == 0 || h == 0 || w > 65536 || h > 65536 || bytes.size() != 12 + n * sizeof(float))
    throw RedisError("redis: live image of inconsistent size");
  Image img;
  img.width = int(w);
  img.height = int(h);
  img.rgb.resize(n);
  std::memcpy(img.rgb.data(), bytes.data() + 12, n * sizeof(float));
  return img;
}

// Tile pixels as Redis keeps them durably (job:<id>:fin): "LTZ1", the float count (uint32), then the
// floats' bytes split into four planes (every float's byte 0, then byte 1, ...), each byte replaced by
// its difference to the one before, deflated (zlib, level 1). Lossless; on path-traced pixels about 0.4x
// of the floats, against 0.5x for the zip EXR of the same image (docs/scale-out.md).
std::string RedisPassScheduler::encodeTilePixels(const std::vector<float>& rgb) {
  const std::size_t n = rgb.size(), bytes = n * sizeof(float);
  if (n > 0xffffffffu) throw std::invalid_argument("encodeTilePixels: too many pixels");
  std::string planes(bytes, '\0');
  const auto* src = reinterpret_cast<const unsigned char*>(rgb.data());
  unsigned char prev = 0;
  std::size_t at = 0;
  for (std::size_t b = 0; b < sizeof(float); ++b)
    for (std::size_t i = 0; i < n; ++i) {
      const unsigned char v = src[i * sizeof(float) + b];
      planes[at++] = char(static_cast<unsigned char>(v - prev));
      prev = v;
    }
  uLongf packed = compressBound(uLong(bytes));
  std::string out(8 + std::size_t(packed), '\0');
  std::memcpy(out.data(), "LTZ1", 4);
  const std::uint32_t count = std::uint32_t(n);
  std::memcpy(out.data() + 4, &count, 4);
  if (compress2(reinterpret_cast<Bytef*>(out.data() + 8), &packed, reinterpret_cast<const Bytef*>(planes.data()),
                uLong(bytes), 1) != Z_OK)
    throw std::runtime_error("encodeTilePixels: deflate failed");
  out.resize(8 + std::size_t(packed));
  return out;
}

std::vector<float> RedisPassScheduler::decodeTilePixels(const std::string& packed) {
  std::uint32_t n = 0;
  if (packed.size() < 8 || packed.compare(0, 4, "LTZ1") != 0) throw RedisError("redis: malformed tile pixels");
  std::memcpy(&n, packed.data() + 4, 4);
  std::string planes(std::size_t(n) * sizeof(float), '\0');
  uLongf size = uLongf(planes.size());
  if (uncompress(reinterpret_cast<Bytef*>(planes.data()), &size, reinterpret_cast<const Bytef*>(packed.data() + 8),
                 uLong(packed.size() - 8)) != Z_OK ||
      size != planes.size())
    throw RedisError("redis: tile pixels do not inflate");
  std::vector<float> rgb(n);
  auto* dst = reinterpret_cast<unsigned char*>(rgb.data());
  unsigned char prev = 0;
  std::size_t at = 0;
  for (std::size_t b = 0; b < sizeof(float); ++b)
    for (std::size_t i = 0; i < n; ++i) {
      prev = static_cast<unsigned char>(prev + static_cast<unsigned char>(planes[at++]));
      dst[i * sizeof(float) + b] = prev;
    }
  return rgb;
}

namespace {

// The argument tail that places a tile's pixels in the frame image (kCommitTile / kRestoreTile): image
// header, image bytes, x0, y0, w, h, frame width.
void appendTilePlacement(Args& argv, const TileGrid& grid, const Tile& r) {
  Image header;
  header.width = grid.width;
  header.height = grid.height;
  argv.push_back(RedisPassScheduler::encodeLiveImage(header));
  argv.push_back(std::to_string(12 + 12 * std::size_t(grid.width) * std::size_t(grid.height)));
  argv.push_back(std::to_string(r.x0));
  argv.push_back(std::to_string(r.y0));
  argv.push_back(std::to_string(r.x1 - r.x0));
  argv.push_back(std::to_string(r.y1 - r.y0));
  argv.push_back(std::to_string(grid.width));
}

}  // namespace

void RedisPassScheduler::restoreFinalTiles(RedisClient& c, const std::string& id) {
  const std::optional<TileGrid> grid = tileGrid(c, id);
  if (!grid) return;
  const std::string k = jobKey(id);
  const auto r = c.pipeline({{"HKEYS", k + ":fin"}, {"SMEMBERS", k + ":imgfin"}});
  std::vector<std::string> have;
  for (const auto& m : r[1].asArray()) have.push_back(m.asString());
  for (const auto& tile : r[0].asArray()) {
    const std::string t = tile.asString();
    if (std::find(have.begin(), have.end(), t) != have.end()) continue;
    const int index = int(toInt(t, -1));
    if (index < 0 || index >= grid->count()) continue;
    const Reply packed = c.command({"HGET", k + ":fin", t});  // one tile at a time: bounded replies
    if (packed.isNil()) continue;
    const Tile rect = grid->rect(index);
    const std::vector<float> rgb = decodeTilePixels(packed.asString());
    if (rgb.size() != 3 * std::size_t(rect.x1 - rect.x0) * std::size_t(rect.y1 - rect.y0))
      throw RedisError("redis: final pixels of tile " + t + " of the wrong size");
    Args argv{options_.prefix, evmax(), id, t};
    appendTilePlacement(argv, *grid, rect);
    argv.emplace_back(reinterpret_cast<const char*>(rgb.data()), rgb.size() * sizeof(float));
    (void)c.eval(kRestoreTile, {}, argv);
  }
}

std::optional<std::uint64_t> RedisPassScheduler::latestImageSpp(RedisClient& c, const std::string& id) {
  const auto r = c.pipeline({{"STRLEN", jobKey(id) + ":img"}, {"HGET", jobKey(id), "img_spp"}});
  for (const auto& x : r)
    if (x.type == Reply::Type::Error) throw RedisError("redis: " + x.str);
  if (r[0].asInteger() == 0) return std::nullopt;
  return r[1].isNil() ? 0 : std::uint64_t(toInt(r[1].asString()));
}

namespace {
// A stored image of `size` bytes read in pieces: Redis copies a reply into the client's output buffer,
// so one GET of a 4K image (100 MB) would double Redis's memory while it is sent.
std::string readPieces(RedisClient& c, const std::string& key, long long size) {
  constexpr long long kPiece = 4 << 20;
  std::string bytes;
  bytes.reserve(std::size_t(size));
  for (long long at = 0; at < size; at += kPiece) {
    const Reply piece = c.command({"GETRANGE", key, std::to_string(at), std::to_string(std::min(size, at + kPiece) - 1)});
    bytes += piece.asString();
  }
  return bytes;
}
}  // namespace

std::optional<std::uint64_t> RedisPassScheduler::latestDenoisedImageSpp(RedisClient& c, const std::string& id) {
  const auto r = c.pipeline(
      {{"STRLEN", jobKey(id) + ":dimg"}, {"STRLEN", jobKey(id) + ":dimgz"}, {"HGET", jobKey(id), "dimg_spp"}});
  for (const auto& x : r)
    if (x.type == Reply::Type::Error) throw RedisError("redis: " + x.str);
  if (r[0].asInteger() == 0 && r[1].asInteger() == 0) return std::nullopt;
  return r[2].isNil() ? 0 : std::uint64_t(toInt(r[2].asString()));
}

std::optional<LiveImage> RedisPassScheduler::latestDenoisedImage(RedisClient& c, const std::string& id) {
  const std::string key = jobKey(id) + ":dimg", packed = jobKey(id) + ":dimgz";
  const auto r = c.pipeline({{"STRLEN", key}, {"STRLEN", packed}, {"HGET", jobKey(id), "dimg_spp"}});
  for (const auto& x : r)
    if (x.type == Reply::Type::Error) throw RedisError("redis: " + x.str);
  LiveImage li;
  li.spp = r[2].isNil() ? 0 : std::uint64_t(toInt(r[2].asString()));
  if (r[0].asInteger() > 0) {
    const std::string bytes = readPieces(c, key, r[0].asInteger());
    if (bytes.empty()) return std::nullopt;
    li.image = std::make_shared<const Image>(decodeLiveImage(bytes));
  } else if (r[1].asInteger() > 0) {
    // A tiled job's final denoised image (compressed; a few MB even at 4K).
    li.image = std::make_shared<const Image>(decodeDenoisedFrame(c.command({"GET", packed}).asString()));
  } else {
    return std::nullopt;
  }
  return li;
}

void RedisPassScheduler::publishDenoised(RedisClient& c, const std::string& id, const Image& image, std::uint64_t spp) {
  const std::string k = jobKey(id);
  const nlohmann::json ev = {
      {"spp", spp},
      {"url", "/v1/jobs/" + id + "/image?format=png&variant=denoised&spp=" + std::to_string(spp)},
      {"variant", "denoised"}};
  const auto r = c.pipeline({{"SET", k + ":dimg", encodeLiveImage(image)},
                             {"HSET", k, "dimg_spp", std::to_string(spp)},
                             {"XADD", k + ":ev", "MAXLEN", "~", evmax(), "*", "type", "image", "data", ev.dump()}});
  for (const auto& x : r)
    if (x.type == Reply::Type::Error) throw RedisError("redis: " + x.str);
}

std::optional<LiveImage> RedisPassScheduler::latestImage(RedisClient& c, const std::string& id) {
  const std::string key = jobKey(id) + ":img";
  auto r = c.pipeline({{"STRLEN", key}, {"HGET", jobKey(id), "img_spp"}, {"HLEN", jobKey(id) + ":fin"},
                       {"SCARD", jobKey(id) + ":imgfin"}});
  for (const auto& x : r)
    if (x.type == Reply::Type::Error) throw RedisError("redis: " + x.str);
  if (r[2].asInteger() > r[3].asInteger()) {
    // A tiled job whose preview lacks final tiles: Redis restarted (the preview is never logged).
    restoreFinalTiles(c, id);
    r[0] = c.command({"STRLEN", key});
  }
  const long long size = r[0].asInteger();
  if (size == 0) return std::nullopt;
  // The pieces of a running tiled job may come from different commits (a preview); a finished image
  // no longer changes.
  const std::string bytes = readPieces(c, key, size);
  if (bytes.empty()) return std::nullopt;  // removed meanwhile
  LiveImage li;
  li.image = std::make_shared<const Image>(decodeLiveImage(bytes));
  li.spp = r[1].isNil() ? 0 : std::uint64_t(toInt(r[1].asString()));
  return li;
}

// ---------------------------------------------------------------------------------------------------
// Worker side

std::optional<RangeTask> RedisPassScheduler::readNew(RedisClient& c, const std::string& band,
                                                     const std::string& consumer) {
  const Reply r = c.command({"XREADGROUP", "GROUP", kGroup, consumer, "COUNT", "1", "STREAMS", streamKey(band), ">"});
  if (r.isNil() || r.size() == 0) return std::nullopt;
  const Reply& entries = r[0][1];
  if (entries.size() == 0) return std::nullopt;
  const Reply& e = entries[0];
  RangeTask t;
  t.band = band;
  t.entry = e[0].asString();
  t.consumer = consumer;
  t.deliveries = 1;
  const auto f = e[1].asMap();
  if (!f.count("job") || !f.count("first") || !f.count("count")) {
    // An entry without its fields: recover the range from the entry index (or forget it).
    reissue(c, band, t.entry);
    return std::nullopt;
  }
  t.job = f.at("job");
  t.first = std::uint64_t(toInt(f.at("first")));
  t.count = std::uint32_t(toInt(f.at("count")));
  t.tile = f.count("tile") ? int(toInt(f.at("tile"), -1)) : -1;
  return t;
}

bool RedisPassScheduler::reissue(RedisClient& c, const std::string& band, const std::string& entry) {
  return c.eval(kReissue, {},
                {options_.prefix, std::to_string(options_.events_maxlen), band, entry,
                 std::to_string(options_.visibility_timeout.count()), ""})
             .asInteger() == 1;
}

void RedisPassScheduler::poison(RedisClient& c, const std::string& band, const std::string& entry, int deliveries) {
  // Not a fencing token here: we JUSTID-claimed the entry for ourselves just before.
  (void)c.eval(kPoison, {},
               {options_.prefix, std::to_string(options_.events_maxlen), band, entry, "lucent-poison",
                std::to_string(deliveries)});
}

bool RedisPassScheduler::handleStale(RedisClient& c, const std::string& band, const std::string& consumer,
                                     std::optional<RangeTask>& out, ClaimStats* stats) {
  const std::string s = streamKey(band);
  const std::string vis = std::to_string(options_.visibility_timeout.count());
  const Reply rows = c.command({"XPENDING", s, kGroup, "IDLE", vis, "-", "+", "16"});
  for (const auto& row : rows.asArray()) {
    const std::string id = row[0].asString();
    const int deliveries = int(row[3].asInteger());
    if (deliveries >= options_.max_deliveries) {
      // Poison: take it without counting another delivery, and end its job failed.
      const Reply r = c.command({"XCLAIM", s, kGroup, "lucent-poison", vis, id, "JUSTID"});
      if (r.size() > 0) {
        poison(c, band, id, deliveries);
        if (stats) ++stats->poisoned;
      } else if (reissue(c, band, id) && stats) {
        ++stats->reissued;
      }
      continue;
    }
    const Reply r = c.command({"XCLAIM", s, kGroup, consumer, vis, id});
    if (r.size() == 0 || r[0].isNil()) {
      // Either a peer was faster, or the entry was trimmed away while pending (Redis 7 then drops it
      // from the PEL): the entry index still knows the range.
      if (reissue(c, band, id) && stats) ++stats->reissued;
      continue;
    }
    const Reply& e = r[0];
    const auto f = e[1].asMap();
    if (!f.count("job") || !f.count("first") || !f.count("count")) {
      c.eval(kReissue, {},
             {options_.prefix, std::to_string(options_.events_maxlen), band, id, vis, consumer});
      if (stats) ++stats->reissued;
      continue;
    }
    // The delivery count after our claim is the fencing token; read it back rather than assume +1.
    const Reply p = c.command({"XPENDING", s, kGroup, id, id, "1"});
    if (p.size() == 0 || p[0][1].asString() != consumer) continue;
    RangeTask t;
    t.band = band;
    t.entry = id;
    t.consumer = consumer;
    t.deliveries = int(p[0][3].asInteger());
    t.job = f.at("job");
    t.first = std::uint64_t(toInt(f.at("first")));
    t.count = std::uint32_t(toInt(f.at("count")));
    t.tile = f.count("tile") ? int(toInt(f.at("tile"), -1)) : -1;
    if (stats) ++stats->reclaimed;
    out = std::move(t);
    return true;
  }
  return false;
}

std::optional<RangeTask> RedisPassScheduler::claim(RedisClient& c, const std::string& consumer,
                                                   std::chrono::milliseconds block, ClaimStats* stats) {
  const auto bands = bandsHighFirst();
  for (int round = 0; round < 2; ++round) {
    // Before looking, note each stream's newest id: an entry added after this point has a larger id,
    // so the blocking XREAD below returns at once for it even if it arrived just after the scan.
    std::vector<std::string> tails;
    if (round == 0 && block.count() > 0) {
      std::vector<Args> last;
      for (const auto& band : bands) last.push_back({"XREVRANGE", streamKey(band), "+", "-", "COUNT", "1"});
      for (const auto& tail : c.pipeline(last))
        tails.push_back(tail.isArray() && tail.size() > 0 ? tail[0][0].asString() : std::string("0-0"));
    }
    try {
      for (const auto& band : bands) {
        std::optional<RangeTask> t;
        if (handleStale(c, band, consumer, t, stats)) return t;
        if ((t = readNew(c, band, consumer))) return t;
      }
    } catch (const RedisError& e) {
      if (!isNoGroup(e)) throw;
      ensureGroups(c);  // a Redis that lost its data: recreate the groups and look again
      continue;
    }
    if (round == 1 || block.count() <= 0) break;
    // Nothing now: wait for a new entry on any band (XREAD does not claim; the scan does, in priority
    // order, on the next round).
    Args read{"XREAD", "COUNT", "1", "BLOCK", std::to_string(block.count()), "STREAMS"};
    for (const auto& band : bands) read.push_back(streamKey(band));
    read.insert(read.end(), tails.begin(), tails.end());
    c.blockingCommand(read, block);
  }
  return std::nullopt;
}

std::optional<JobState> RedisPassScheduler::start(RedisClient& c, const RangeTask& t) {
  const Reply r = c.eval(kStart, {},
                         {options_.prefix, std::to_string(options_.events_maxlen), t.job, std::to_string(t.deliveries)});
  if (r.asString() == "gone") return std::nullopt;
  return parseState(r.asString());
}

bool RedisPassScheduler::heartbeat(RedisClient& c, const RangeTask& t) {
  return c.eval(kHeartbeat, {},
                {options_.prefix, std::to_string(options_.events_maxlen), t.band, t.entry, t.consumer,
                 std::to_string(t.deliveries)})
             .asInteger() > 0;
}

CommitResult RedisPassScheduler::commit(RedisClient& c, const RangeTask& t, const std::string& film_bytes,
                                        const Counters& counters) {
  Args argv{options_.prefix,         std::to_string(options_.events_maxlen), t.band, t.entry, t.consumer,
            std::to_string(t.deliveries), t.job, std::to_string(t.first), film_bytes};
  return evalCommit(c, kCommit, std::move(argv), counters);
}

CommitResult RedisPassScheduler::commitTile(RedisClient& c, const RangeTask& t, const TileGrid& grid, double variance,
                                            const std::vector<float>& rgb, const Counters& counters) {
  const Tile r = grid.rect(t.tile);
  const int w = r.x1 - r.x0, h = r.y1 - r.y0;
  if (rgb.size() != 3 * std::size_t(w) * std::size_t(h)) throw std::invalid_argument("commitTile: pixels of the wrong size");
  Args argv{options_.prefix,
            std::to_string(options_.events_maxlen),
            t.band,
            t.entry,
            t.consumer,
            std::to_string(t.deliveries),
            t.job,
            std::to_string(t.first),
            std::to_string(t.count),
            std::to_string(t.tile),
            (std::isfinite(variance) ? fmt(variance) : std::string("inf")) + " " + std::to_string(w * h)};
  appendTilePlacement(argv, grid, r);
  argv.emplace_back(reinterpret_cast<const char*>(rgb.data()), rgb.size() * sizeof(float));
  // The tile's last range: its pixels are the final image's, kept durably (compressed).
  const bool last = grid.spp > 0 && t.first + t.count >= grid.spp;
  argv.push_back(last ? encodeTilePixels(rgb) : std::string());
  return evalCommit(c, kCommitTile, std::move(argv), counters);
}

std::optional<TileGrid> RedisPassScheduler::tileGrid(RedisClient& c, const std::string& id) {
  const Reply r = c.command({"HMGET", jobKey(id), "tiles", "tile_px", "width", "height", "target_spp"});
  if (r[0].isNil() || toInt(r[0].str) <= 0 || r[1].isNil() || r[2].isNil() || r[3].isNil()) return std::nullopt;
  TileGrid g{int(toInt(r[2].str)), int(toInt(r[3].str)), int(toInt(r[1].str)),
             r[4].isNil() ? 0 : std::uint64_t(toInt(r[4].str))};
  if (g.width <= 0 || g.height <= 0 || g.tile <= 0 || g.count() != toInt(r[0].str)) return std::nullopt;
  return g;
}

std::string RedisPassScheduler::spoolDir(const std::string& id) const {
  return (std::filesystem::path(options_.spool) / id).string();
}

std::string RedisPassScheduler::tileFilmPath(const std::string& id, int tile, std::uint64_t spp) const {
  return (std::filesystem::path(spoolDir(id)) / ("t" + std::to_string(tile) + "-s" + std::to_string(spp) + ".film"))
      .string();
}

void RedisPassScheduler::drop(RedisClient& c, const RangeTask& t) {
  (void)c.eval(kDrop, {}, {options_.prefix, std::to_string(options_.events_maxlen), t.band, t.entry, t.consumer});
}

void RedisPassScheduler::release(RedisClient& c, const RangeTask& t, const std::string& error) {
  (void)c.eval(kRelease, {},
               {options_.prefix, std::to_string(options_.events_maxlen), t.band, t.entry, t.consumer,
                std::to_string(t.deliveries), t.job, error.substr(0, 2000),
                std::to_string(options_.visibility_timeout.count() + 1)});
}

bool RedisPassScheduler::fail(RedisClient& c, const std::string& id, const std::string& error) {
  return c.eval(kFail, {}, {options_.prefix, std::to_string(options_.events_maxlen), id, error}).asInteger() == 1;
}

void RedisPassScheduler::cleanup(RedisClient& c, const std::string& id) {
  (void)c.eval(kCleanup, {}, {options_.prefix, std::to_string(options_.events_maxlen), id});
}

void RedisPassScheduler::issue(RedisClient& c, const std::string& id) {
  (void)c.eval(kIssue, {}, {options_.prefix, std::to_string(options_.events_maxlen), id});
}

RedisPassScheduler::Watch RedisPassScheduler::watch(RedisClient& c, const std::string& id) {
  const Reply r = c.command({"HMGET", jobKey(id), "state", "cancel", "started", "seconds_budget", "merged"});
  Watch w;
  if (r[0].isNil()) return {true, "gone"};
  if (r[1].isString() && r[1].str == "1") return {true, "cancelled"};
  if (r[0].str != "running") return {true, "ended"};
  const double budget = r[3].isNil() ? 0 : toDouble(r[3].str, 0);
  if (budget > 0 && !r[4].isNil() && toInt(r[4].str) > 0) {
    const double started = toDouble(r[2].isNil() ? "" : r[2].str);
    if (started > 0 && redisTime(c) - started >= budget) return {true, "budget"};
  }
  return w;
}

bool RedisPassScheduler::publishPreview(RedisClient& c, const std::string& id, const Film& film, std::uint64_t spp) {
  const std::string k = jobKey(id);
  for (int attempt = 0; attempt < 3; ++attempt) {
    c.command({"WATCH", k});
    const Reply h = c.command({"HMGET", k, "state", "merged", "target_spp", "started", "report", "convergence", "img_spp"});
    auto str = [&](std::size_t i) { return h[i].isNil() ? std::string() : h[i].str; };
    if (str(0) != "running" || toInt(str(1)) != 0 || std::uint64_t(toInt(str(6))) >= spp) {
      c.command({"UNWATCH"});
      return false;
    }
    const std::uint64_t target = std::uint64_t(toInt(str(2)));
    const double started = toDouble(str(3), 0);
    const double elapsed = started > 0 ? std::max(0.0, redisTime(c) - started) : 0.0;
    const double error = film.errorEstimate();
    nlohmann::json report = nlohmann::json::parse(str(4), nullptr, false);
    if (!report.is_object()) report = nlohmann::json::object();
    const double fraction = target > 0 ? std::min(1.0, double(spp) / double(target)) : 0.0;
    // The remaining samples at the rate so far (an adaptive job's later samples go to fewer pixels, so
    // this is an upper bound there).
    const double eta = spp > 0 && target > spp ? elapsed / double(spp) * double(target - spp) : 0.0;
    report["progress"] = {{"spp", spp},         {"target_spp", target}, {"seconds", elapsed},
                          {"eta_seconds", eta}, {"fraction", fraction}};
    const nlohmann::json errorJson = std::isfinite(error) ? nlohmann::json(error) : nlohmann::json(nullptr);
    report["error_estimate"] = errorJson;
    nlohmann::json conv = nlohmann::json::parse(str(5), nullptr, false);
    if (!conv.is_array()) conv = nlohmann::json::array();
    conv.push_back({{"spp", spp}, {"seconds", elapsed}, {"error", errorJson}});
    if (film.hasAdaptiveState() || report.contains("adaptive")) putAdaptive(report, &conv.back(), adaptiveStats(film));
    const nlohmann::json img = {{"spp", spp}, {"url", "/v1/jobs/" + id + "/image?format=png&spp=" + std::to_string(spp)}};
    const auto replies = c.pipeline(
        {{"MULTI"},
         {"SET", k + ":img", encodeLiveImage(film.resolve())},
         {"HSET", k, "img_spp", std::to_string(spp), "report", report.dump(), "convergence", conv.dump()},
         {"XADD", k + ":ev", "MAXLEN", "~", evmax(), "*", "type", "progress", "data", report.dump()},
         {"XADD", k + ":ev", "MAXLEN", "~", evmax(), "*", "type", "image", "data", img.dump()},
         {"EXEC"}});
    const Reply& exec = replies.back();
    if (exec.type == Reply::Type::Error) throw RedisError("redis: preview transaction: " + exec.str);
    if (!exec.isNil()) return true;  // else the job changed meanwhile (a merge, a cancel): look again
  }
  return false;
}

MergeOutcome RedisPassScheduler::merge(RedisClient& c, const std::string& id) {
  const std::string k = jobKey(id);
  MergeOutcome out;
  for (int attempt = 0; attempt < 50; ++attempt) {
    c.command({"WATCH", k});
    const Reply h = c.command({"HMGET", k, "state", "merged", "target_spp", "range_spp", "seconds_budget",
                               "target_error", "started", "version", "report", "convergence", "tiles"});
    auto str = [&](std::size_t i) { return h[i].isNil() ? std::string() : h[i].str; };
    if (str(0) != "running") {
      c.command({"UNWATCH"});
      out.merged_spp = std::uint64_t(toInt(str(1)));
      return out;
    }
    const std::uint64_t merged = std::uint64_t(toInt(str(1)));
    const std::uint64_t target = std::uint64_t(toInt(str(2)));
    const std::uint64_t range = std::max<std::uint64_t>(1, std::uint64_t(toInt(str(3))));
    const double budget = toDouble(str(4), 0);
    const double target_error = toDouble(str(5), 0);
    const double started = toDouble(str(6), 0);
    const long long version = toInt(str(7));
    const int tiles = int(toInt(str(10)));

    // Contiguous committed ranges after the merged prefix, in range order.
    std::vector<std::pair<std::uint64_t, std::string>> ready;
    std::uint64_t next = merged;
    // A tiled job instead: the range ends every tile has reached (each tile's film is in the spool,
    // its pixels already in the preview); the frame's error is the pixel-weighted mean of the tiles'.
    std::vector<std::uint64_t> frames;
    double tiled_error = 0;
    while (tiles > 0 && next < target) {
      const std::uint64_t spp = next + std::min(range, target - next);
      const Reply n = c.command({"HGET", k + ":estn", std::to_string(spp)});
      if (n.isNil() || toInt(n.str) < tiles) break;
      frames.push_back(spp);
      next = spp;
    }
    if (!frames.empty()) tiled_error = frameError(c, k + ":est", next, tiles);
    while (tiles == 0 && next < target) {
      const Reply r = c.command({"GET", k + ":r:" + std::to_string(next)});
      if (r.isNil()) break;
      ready.emplace_back(next, r.asString());
      next += std::min(range, target - next);
    }
    const bool advanced = tiles > 0 ? !frames.empty() : !ready.empty();

    Film film;
    bool have_film = false;
    {
      std::lock_guard lock(cache_mutex_);
      if (cache_.job == id && cache_.version == version) {
        film = cache_.film;
        have_film = true;
      }
    }
    if (!have_film && merged > 0 && tiles == 0) {
      const Reply f = c.command({"GET", k + ":film"});
      if (!f.isNil()) {
        film = Film::deserialize(f.asString());
        have_film = true;
      }
    }
    for (const auto& [first, bytes] : ready) {
      Film part = Film::deserialize(bytes);
      if (!have_film) {
        film = Film(part.width(), part.height());
        have_film = true;
      }
      film.merge(part);  // in range order: the sum's rounding is the same on any number of workers
    }
    const double now = redisTime(c);
    const double elapsed = started > 0 ? std::max(0.0, now - started) : 0.0;
    const double error = tiles > 0 ? tiled_error : (have_film && next > 0 ? film.errorEstimate() : 0.0);
    bool finished = next >= target;
    if (next > 0 && budget > 0 && elapsed >= budget) finished = true;
    if (next > 0 && target_error > 0 && error <= target_error) finished = true;
    if (!advanced && !finished) {
      c.command({"UNWATCH"});
      out.merged_spp = merged;
      return out;
    }

    // The status document: the server's initial report with progress, error and counters brought up
    // to date; the convergence series gains one point per merge.
    nlohmann::json report = nlohmann::json::parse(str(8), nullptr, false);
    if (!report.is_object()) report = nlohmann::json::object();
    double eta = 0;
    if (!finished && next > 0) {
      const double per_spp = elapsed / double(next);
      eta = per_spp * double(target - next);
      if (target_error > 0 && error > target_error) {
        // The embedded queue's model (renderer/render/Eta.h: the trend of the last power-of-two merges,
        // the rate of the latest half of the samples) over the merges so far and this one; a plain
        // spp^-1/2 extrapolation while it has no trend yet.
        std::vector<PassReport> passes = parseConvergence(str(9));
        passes.push_back(PassReport{next, elapsed, error});
        const std::optional<double> left = targetErrorEta(passes, target_error, recentSecondsPerSpp(passes, per_spp));
        eta = std::min(eta, left ? *left
                                 : per_spp * double(next) * ((error * error) / (target_error * target_error) - 1.0));
      }
      if (budget > 0) eta = std::min(eta, std::max(0.0, budget - elapsed));
    }
    double fraction = target > 0 ? double(next) / double(target) : 1.0;
    if (budget > 0) fraction = std::max(fraction, std::min(1.0, elapsed / budget));
    if (target_error > 0 && error > 0) fraction = std::max(fraction, std::min(1.0, target_error / error));
    if (finished) fraction = 1.0;
    report["progress"] = {{"spp", next},          {"target_spp", target}, {"seconds", elapsed},
                          {"eta_seconds", eta},   {"fraction", fraction}};
    if (finished)
      report["stop_reason"] = next >= target ? "spp" : (budget > 0 && elapsed >= budget ? "seconds" : "target_error");
    // An adaptive job (one range, see submit; the API's initial report has its "adaptive" object, the
    // film its test state once a test ran): mean spp and converged share from the merged film, spp the
    // most any pixel holds, and "converged" when every pixel stopped before spp, as RenderReport.
    std::optional<AdaptiveStats> adaptive;
    if (have_film && (film.hasAdaptiveState() || report.contains("adaptive"))) {
      adaptive = adaptiveStats(film);
      std::uint32_t most = 0;
      for (int y = 0; y < film.height(); ++y)
        for (int x = 0; x < film.width(); ++x) most = std::max(most, std::uint32_t(film.pixel(x, y).n));
      report["progress"]["spp"] = std::min<std::uint64_t>(next, most);
      putAdaptive(report, nullptr, *adaptive);
      if (finished && adaptive->converged >= 1.0 && most < target) report["stop_reason"] = "converged";
    }
    report["error_estimate"] = error;
    nlohmann::json counters = nlohmann::json::object();
    for (const auto& [name, v] : c.command({"HGETALL", k + ":counters"}).asMap()) counters[name] = toInt(v);
    report["counters"] = counters;
    nlohmann::json conv = nlohmann::json::parse(str(9), nullptr, false);
    if (!conv.is_array()) conv = nlohmann::json::array();
    if (advanced) {
      conv.push_back({{"spp", next}, {"seconds", elapsed}, {"error", error}});
      if (adaptive) conv.back()["mean_spp"] = adaptive->mean_spp, conv.back()["converged"] = adaptive->converged;
    }

    // A job that denoises: the final image denoised by the merge that finishes it (from the merged film,
    // or a tiled job's spool films), a preview after the other merges of a whole-frame job. Kept across
    // a retried transaction.
    const FarmDenoised* denoised = nullptr;
    const bool denoise = report.contains("plan") && report["plan"].is_object() && report["plan"].contains("denoise") &&
                         report["plan"]["denoise"].is_object() && report["plan"]["denoise"].value("enabled", false);
    const bool denoiseNow = denoise && next > 0 &&
                            (finished ? (tiles > 0 || have_film)
                                      : (advanced && tiles == 0 && have_film &&
                                         std::size_t(film.width()) * std::size_t(film.height()) <= kMaxFarmPreviewPixels));
    if (denoiseNow) {
      std::lock_guard lock(denoise_mutex_);
      if (denoise_cache_.job != id || denoise_cache_.spp != next || denoise_cache_.final != finished) {
        std::optional<TileGrid> grid;
        if (tiles > 0) grid = tileGrid(c, id);
        denoise_cache_.result = grid ? denoiseTiledFrame(*grid, next, [&](int t, std::uint64_t s) { return tileFilmPath(id, t, s); })
                                     : denoiseFrame(film, finished);
        denoise_cache_.job = id, denoise_cache_.spp = next, denoise_cache_.final = finished;
      }
      denoised = &denoise_cache_.result;
      const double e = denoised->error;
      report["denoised_error_estimate"] = e >= 0 && std::isfinite(e) ? nlohmann::json(e) : nlohmann::json(nullptr);
      report["denoise"] = {{"spp", next}, {"final", finished}};
      if (advanced && !conv.empty() && e >= 0) {
        conv.back()["denoised_error"] = std::isfinite(e) ? nlohmann::json(e) : nlohmann::json(nullptr);
        conv.back()["denoiser"] = finished ? "final" : "preview";
      }
    }

    const std::string evmax = std::to_string(options_.events_maxlen);
    std::vector<Args> tx{{"MULTI"}};
    if (have_film && !ready.empty()) {
      tx.push_back({"SET", k + ":film", film.serialize()});
      tx.push_back({"SET", k + ":img", encodeLiveImage(film.resolve())});
    }
    for (const auto& [first, bytes] : ready) tx.push_back({"DEL", k + ":r:" + std::to_string(first)});
    for (const std::uint64_t spp : frames) {
      Args del{"HDEL", k + ":est"};
      for (int t = 0; t < tiles; ++t) del.push_back(std::to_string(spp) + ":" + std::to_string(t));
      tx.push_back(std::move(del));
      tx.push_back({"HDEL", k + ":estn", std::to_string(spp)});
    }
    tx.push_back({"HSET", k, "merged", std::to_string(next), "version", std::to_string(version + 1), "report",
                  report.dump(), "convergence", conv.dump(), "img_spp", std::to_string(next)});
    tx.push_back({"XADD", k + ":ev", "MAXLEN", "~", evmax, "*", "type", "progress", "data", report.dump()});
    if (advanced) {
      const nlohmann::json img = {
          {"spp", next}, {"url", "/v1/jobs/" + id + "/image?format=png&spp=" + std::to_string(next)}};
      tx.push_back({"XADD", k + ":ev", "MAXLEN", "~", evmax, "*", "type", "image", "data", img.dump()});
    }
    if (denoised) {
      // A tiled job's final denoised image compressed (it is durable, and the AOF should not hold 12 bytes
      // a pixel of it), a whole-frame job's as its raw image is kept.
      if (tiles > 0) {
        tx.push_back({"SET", k + ":dimgz", encodeDenoisedFrame(denoised->image)});
        tx.push_back({"DEL", k + ":dimg"});
      } else {
        tx.push_back({"SET", k + ":dimg", encodeLiveImage(denoised->image)});
      }
      tx.push_back({"HSET", k, "dimg_spp", std::to_string(next)});
      const nlohmann::json img = {
          {"spp", next},
          {"url", "/v1/jobs/" + id + "/image?format=png&variant=denoised&spp=" + std::to_string(next)},
          {"variant", "denoised"}};
      tx.push_back({"XADD", k + ":ev", "MAXLEN", "~", evmax, "*", "type", "image", "data", img.dump()});
    }
    if (finished) {
      tx.push_back({"HSET", k, "state", "done", "finished", fmt(now), "error", ""});
      tx.push_back({"HINCRBY", k, "completions", "1"});
      tx.push_back({"ZREM", options_.prefix + "running", id});
      tx.push_back({"ZREM", options_.prefix + "queued", id});
      tx.push_back({"HINCRBY", options_.prefix + "nstate", "done", "1"});
      tx.push_back({"INCR", options_.prefix + "completions"});
      nlohmann::json done = report;
      done["state"] = "done";
      done["error"] = "";
      tx.push_back({"XADD", k + ":ev", "MAXLEN", "~", evmax, "*", "type", "done", "data", done.dump()});
    }
    tx.push_back({"EXEC"});
    const auto replies = c.pipeline(tx);
    const Reply& exec = replies.back();
    if (exec.type == Reply::Type::Error) throw RedisError("redis: merge transaction: " + exec.str);
    if (exec.isNil()) continue;  // someone changed the record meanwhile: look again
    if (have_film) {
      std::lock_guard lock(cache_mutex_);
      cache_.job = id;
      cache_.version = version + 1;
      cache_.film = std::move(film);
    }
    out.merged_spp = next;
    out.ranges_merged += int(ready.size());
    if (finished) {
      out.finished = true;
      cleanup(c, id);
      return out;
    }
    // More may have become contiguous while we merged; the loop looks again (cheaply: one GET).
  }
  return out;
}

void RedisPassScheduler::sweepSpool(RedisClient& c) {
  // The tile films of jobs that ended (done, failed, cancelled) or are gone: the finishing worker removes
  // its job's, this catches the rest (a worker that died, a cancel).
  if (options_.spool.empty()) return;
  std::error_code ec;
  std::vector<std::string> ids;
  for (std::filesystem::directory_iterator it(options_.spool, ec), end; !ec && it != end; it.increment(ec))
    if (it->is_directory(ec)) ids.push_back(it->path().filename().string());
  for (const std::string& id : ids) {
    const Reply st = c.command({"HGET", jobKey(id), "state"});
    if (st.isString() && (st.str == "queued" || st.str == "running")) continue;
    std::filesystem::remove_all(spoolDir(id), ec);
  }
}

void RedisPassScheduler::sweep(RedisClient& c, ClaimStats* stats) {
  // Running jobs: merge what a dead committer left, end jobs whose budget ran out, refill windows.
  const Reply running = c.command({"ZRANGE", options_.prefix + "running", "0", "-1"});
  for (const auto& id : running.asArray()) {
    merge(c, id.asString());
    issue(c, id.asString());
  }
  sweepSpool(c);
  // The entry index: entries trimmed before delivery are issued again; those of ended jobs forgotten.
  std::string cursor = "0";
  int rounds = 0;
  do {
    const Reply r = c.command({"HSCAN", options_.prefix + "entries", cursor, "COUNT", "200"});
    cursor = r[0].asString();
    const auto fields = r[1].asMap();
    std::vector<std::pair<std::string, std::string>> keys;
    std::vector<Args> probes;
    for (const auto& [m, v] : fields) {
      const auto colon = m.find(':');
      if (colon == std::string::npos) continue;
      keys.emplace_back(m.substr(0, colon), m.substr(colon + 1));
      probes.push_back({"XRANGE", streamKey(keys.back().first), keys.back().second, keys.back().second});
    }
    const auto found = c.pipeline(probes);
    for (std::size_t i = 0; i < keys.size(); ++i) {
      if (found[i].isArray() && found[i].size() > 0) continue;
      if (reissue(c, keys[i].first, keys[i].second) && stats) ++stats->reissued;
    }
  } while (cursor != "0" && ++rounds < 50);
}

}  // namespace lucent::server
