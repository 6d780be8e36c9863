#include "server/jobs/RedisPassScheduler.h"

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

// Shared Lua helpers, prepended to every script. ARGV[1] is always the key prefix and ARGV[2] the event
// stream cap, so that one script text serves any prefix (and is loaded once per server).
constexpr const char* kPrelude = R"LUA(
local P = ARGV[1]
local EVMAX = ARGV[2]
local G = 'workers'
local function jk(id) return P .. 'job:' .. id end
local function now()
  local t = redis.call('TIME')
  return tonumber(t[1]) + tonumber(t[2]) / 1e6
end
local function event(id, typ, data)
  redis.call('XADD', jk(id) .. ':ev', 'MAXLEN', '~', EVMAX, '*', 'type', typ, 'data', data)
end
-- Forgets every outstanding range of a job: unread entries vanish, pending ones are acknowledged (their
-- workers then fail the fencing check and stop).
local function cleanup(id)
  local es = jk(id) .. ':entries'
  for _, m in ipairs(redis.call('SMEMBERS', es)) do
    local band, eid = string.match(m, '^(.-):(.+)$')
    local s = P .. 'q:' .. band
    redis.call('XACK', s, G, eid)
    redis.call('XDEL', s, eid)
    redis.call('HDEL', P .. 'entries', m)
  end
  redis.call('DEL', es, jk(id) .. ':tm', jk(id) .. ':est', jk(id) .. ':estn')
  for _, f in ipairs(redis.call('SMEMBERS', jk(id) .. ':done')) do
    redis.call('DEL', jk(id) .. ':r:' .. f)
  end
end
local function terminal(id, state, err)
  local k = jk(id)
  redis.call('HSET', k, 'state', state, 'finished', string.format('%.6f', now()), 'error', err)
  redis.call('ZREM', P .. 'queued', id)
  redis.call('ZREM', P .. 'running', id)
  redis.call('HINCRBY', P .. 'nstate', state, 1)
  -- The final event carries the report plus state and error, like the embedded queue's. Spliced as
  -- text: a cjson round trip would turn empty arrays of the report into objects.
  local extra = '"state":' .. cjson.encode(state) .. ',"error":' .. cjson.encode(err)
  local body = string.match(redis.call('HGET', k, 'report') or '', '^%s*{(.*)}%s*$')
  local data
  if body and string.match(body, '%S') then data = '{' .. body .. ',' .. extra .. '}' else data = '{' .. extra .. '}' end
  event(id, state, data)
  cleanup(id)
end
-- Adds one entry (a range, of one tile when tile ~= '') to a band's stream and indexes it.
local function addEntry(band, id, first, count, tile)
  local s = P .. 'q:' .. band
  local eid
  local v = id .. ' ' .. first .. ' ' .. count
  if tile ~= '' then
    eid = redis.call('XADD', s, '*', 'job', id, 'first', first, 'count', count, 'tile', tile)
    v = v .. ' ' .. tile
  else
    eid = redis.call('XADD', s, '*', 'job', id, 'first', first, 'count', count)
  end
  local m = band .. ':' .. eid
  redis.call('HSET', P .. 'entries', m, v)
  redis.call('SADD', jk(id) .. ':entries', m)
end
-- Issues ranges until the job's window (in samples ahead of the merged prefix) is full. (A tiled job
-- issues each tile's next range when the tile commits one.)
local function issue(id)
  local k = jk(id)
  local h = redis.call('HMGET', k, 'state', 'target_spp', 'range_spp', 'window', 'issued', 'merged', 'band', 'tiles')
  if h[1] ~= 'queued' and h[1] ~= 'running' then return 0 end
  if tonumber(h[8] or '0') > 0 then return 0 end
  local target, rs, window = tonumber(h[2]), tonumber(h[3]), tonumber(h[4])
  local issued, merged, band = tonumber(h[5]), tonumber(h[6]), h[7]
  local n = 0
  while issued < target and (issued - merged) < window * rs do
    local count = math.min(rs, target - issued)
    addEntry(band, id, string.format('%d', issued), string.format('%d', count), '')
    issued = issued + count
    n = n + 1
  end
  redis.call('HSET', k, 'issued', string.format('%d', issued))
  return n
end
-- True if entry `eid` of stream `s` is pending for `consumer` with exactly `deliveries` deliveries.
local function owned(s, eid, consumer, deliveries)
  local p = redis.call('XPENDING', s, G, eid, eid, 1)
  if #p == 0 or p[1][2] ~= consumer then return false end
  if deliveries and tonumber(p[1][4]) ~= tonumber(deliveries) then return false end
  return true
end
-- The start of a commit: 'stale' unless the claim is still this consumer's with this delivery count
-- (the fencing token); else the entry is taken off its stream and the indexes, and 'dropped' is returned
-- if its job is no longer running (nil: go on and store the result).
local function settle(band, eid, consumer, deliveries, id)
  local s = P .. 'q:' .. band
  if not owned(s, eid, consumer, deliveries) then return 'stale' end
  local m = band .. ':' .. eid
  redis.call('XACK', s, G, eid)
  redis.call('XDEL', s, eid)
  redis.call('HDEL', P .. 'entries', m)
  redis.call('SREM', jk(id) .. ':entries', m)
  if redis.call('HGET', jk(id), 'state') ~= 'running' then return 'dropped' end
  return nil
end
-- Writes one tile's pixels (`rgb`: floats, row-major) into the job's preview image, made at the first
-- write (`header` of the frame image, `bytes` its size), and never logged nor replicated: the preview
-- lives in memory; what must survive a restart is each tile's final pixels, compressed, in job:<id>:fin.
local function writeTile(k, header, bytes, x0, y0, w, hh, W, rgb)
  redis.set_repl(redis.REPL_NONE)
  local img = k .. ':img'
  if redis.call('EXISTS', img) == 0 then
    redis.call('SETRANGE', img, bytes - 1, '\0')
    redis.call('SETRANGE', img, 0, header)
    redis.call('DEL', k .. ':imgfin')
  end
  local row = w * 12
  for r = 0, hh - 1 do
    redis.call('SETRANGE', img, 12 + ((y0 + r) * W + x0) * 12, string.sub(rgb, r * row + 1, (r + 1) * row))
  end
  redis.set_repl(redis.REPL_ALL)
end
)LUA";

std::string script(const char* body) { return std::string(kPrelude) + body; }

// ARGV: 3 id, 4 max_queued, 5 priority, 6 band, 7 scene, 8 mode, 9 report, 10 created, 11 target_spp,
// 12 range_spp, 13 window, 14 seconds_budget, 15 target_error, 16 tiles (0: not tiled), 17 tile_px,
// 18 width, 19 height
const std::string kSubmit = script(R"LUA(
local id = ARGV[3]
local k = jk(id)
if redis.call('EXISTS', k) == 1 then return 'exists' end
if redis.call('ZCARD', P .. 'queued') >= tonumber(ARGV[4]) then return 'full' end
local seq = redis.call('INCR', P .. 'seq')
redis.call('HSET', k, 'id', id, 'state', 'queued', 'priority', ARGV[5], 'band', ARGV[6], 'scene', ARGV[7],
  'mode', ARGV[8], 'report', ARGV[9], 'convergence', '[]', 'error', '', 'created', ARGV[10], 'started', '0',
  'finished', '0', 'attempts', '0', 'cancel', '0', 'target_spp', ARGV[11], 'range_spp', ARGV[12],
  'window', ARGV[13], 'issued', '0', 'merged', '0', 'seconds_budget', ARGV[14], 'target_error', ARGV[15],
  'version', '0', 'completions', '0', 'seq', seq, 'tiles', ARGV[16])
redis.call('ZADD', P .. 'jobs', seq, id)
redis.call('ZADD', P .. 'queued', seq, id)
local tiles = tonumber(ARGV[16])
if tiles > 0 then
  -- The first range of every tile: the whole frame at low spp first; each commit issues its tile's next.
  redis.call('HSET', k, 'tile_px', ARGV[17], 'width', ARGV[18], 'height', ARGV[19])
  local count = string.format('%d', math.min(tonumber(ARGV[12]), tonumber(ARGV[11])))
  for t = 0, tiles - 1 do addEntry(ARGV[6], id, '0', count, string.format('%d', t)) end
else
  issue(id)
end
return 'ok'
)LUA");

// ARGV: 3 id, 4 deliveries of the claim
const std::string kStart = script(R"LUA(
local id = ARGV[3]
local k = jk(id)
local st = redis.call('HGET', k, 'state')
if not st then return 'gone' end
if st == 'queued' then
  redis.call('HSET', k, 'state', 'running', 'started', string.format('%.6f', now()))
  redis.call('HINCRBY', k, 'attempts', 1)
  redis.call('ZREM', P .. 'queued', id)
  redis.call('ZADD', P .. 'running', redis.call('HGET', k, 'seq'), id)
  return 'running'
end
if st == 'running' and tonumber(ARGV[4]) > 1 then redis.call('HINCRBY', k, 'attempts', 1) end
return st
)LUA");

// ARGV: 3 band, 4 entry, 5 consumer, 6 deliveries
const std::string kHeartbeat = script(R"LUA(
local s = P .. 'q:' .. ARGV[3]
if not owned(s, ARGV[4], ARGV[5], ARGV[6]) then return 0 end
local r = redis.call('XCLAIM', s, G, ARGV[5], 0, ARGV[4], 'JUSTID')
return #r
)LUA");

// ARGV: 3 band, 4 entry, 5 consumer, 6 deliveries, 7 id, 8 first, 9 film, 10.. counter name/value pairs
const std::string kCommit = script(R"LUA(
local id = ARGV[7]
local k = jk(id)
local refused = settle(ARGV[3], ARGV[4], ARGV[5], ARGV[6], id)
if refused then return refused end
if redis.call('SADD', k .. ':done', ARGV[8]) == 0 then return 'duplicate' end
redis.call('SET', k .. ':r:' .. ARGV[8], ARGV[9])
redis.call('HINCRBY', k .. ':workers', ARGV[5], 1)  -- who rendered what (metrics, tests)
for i = 10, #ARGV - 1, 2 do redis.call('HINCRBY', k .. ':counters', ARGV[i], ARGV[i + 1]) end
return 'ok'
)LUA");

// ARGV: 3 band, 4 entry, 5 consumer, 6 deliveries, 7 id, 8 first, 9 count, 10 tile, 11 "variance pixels",
// 12 image header, 13 image bytes, 14 x0, 15 y0, 16 w, 17 h, 18 frame width, 19 tile pixels (floats),
// 20 the tile pixels compressed (encodeTilePixels; '' unless this is the tile's last range),
// 21.. counter name/value pairs
const std::string kCommitTile = script(R"LUA(
local id = ARGV[7]
local k = jk(id)
local h = redis.call('HMGET', k, 'target_spp', 'range_spp')
local target = tonumber(h[1] or '0')
-- (Checked before any write: a script's writes are not undone by an error.)
if target > 0 and tonumber(ARGV[8]) + tonumber(ARGV[9]) >= target and ARGV[20] == '' then
  return redis.error_reply('commitTile: the last range of a tile needs its packed pixels')
end
local refused = settle(ARGV[3], ARGV[4], ARGV[5], ARGV[6], id)
if refused then return refused end
local first, count, tile = tonumber(ARGV[8]), tonumber(ARGV[9]), ARGV[10]
-- The tile's spp is the commit's precondition: a range is added once, on top of the one before.
if tonumber(redis.call('HGET', k .. ':tm', tile) or '0') ~= first then return 'duplicate' end
local spp = first + count
local sp = string.format('%d', spp)
redis.call('HSET', k .. ':tm', tile, sp)
redis.call('HSET', k .. ':est', sp .. ':' .. tile, ARGV[11])
redis.call('HINCRBY', k .. ':estn', sp, 1)
redis.call('HINCRBY', k .. ':workers', ARGV[5], 1)
for i = 21, #ARGV - 1, 2 do redis.call('HINCRBY', k .. ':counters', ARGV[i], ARGV[i + 1]) end
if spp < target then
  addEntry(ARGV[3], id, sp, string.format('%d', math.min(tonumber(h[2]), target - spp)), tile)
end
-- The preview: the tile's rows written in place into the job's frame image, in memory only. The tile's
-- last range also stores its pixels compressed in :fin, the one durable copy of the final image (the AOF
-- holds them once, compressed); :imgfin is the set of tiles whose final pixels the preview holds, so a
-- reader can tell which ones a restarted Redis lost (RedisPassScheduler::latestImage restores them).
writeTile(k, ARGV[12], tonumber(ARGV[13]), tonumber(ARGV[14]), tonumber(ARGV[15]), tonumber(ARGV[16]),
  tonumber(ARGV[17]), tonumber(ARGV[18]), ARGV[19])
if spp >= target then
  redis.call('HSET', k .. ':fin', tile, ARGV[20])
  redis.set_repl(redis.REPL_NONE)
  redis.call('SADD', k .. ':imgfin', tile)
  redis.set_repl(redis.REPL_ALL)
end
return 'ok'
)LUA");

// Puts one tile's final pixels back into the preview image after a Redis restart lost it (the preview is
// never logged). ARGV: 3 id, 4 tile, 5 image header, 6 image bytes, 7 x0, 8 y0, 9 w, 10 h, 11 frame
// width, 12 the tile's pixels (floats, decoded from :fin).
const std::string kRestoreTile = script(R"LUA(
local k = jk(ARGV[3])
if redis.call('HEXISTS', k .. ':fin', ARGV[4]) == 0 then return 0 end
writeTile(k, ARGV[5], tonumber(ARGV[6]), tonumber(ARGV[7]), tonumber(ARGV[8]), tonumber(ARGV[9]),
  tonumber(ARGV[10]), tonumber(ARGV[11]), ARGV[12])
redis.set_repl(redis.REPL_NONE)
redis.call('SADD', k .. ':imgfin', ARGV[4])
redis.set_repl(redis.REPL_ALL)
return 1
)LUA");

// ARGV: 3 band, 4 entry, 5 consumer
const std::string kDrop = script(R"LUA(
local s = P .. 'q:' .. ARGV[3]
local eid = ARGV[4]
if not owned(s, eid, ARGV[5], nil) then return 0 end
redis.call('XACK', s, G, eid)
redis.call('XDEL', s, eid)
local m = ARGV[3] .. ':' .. eid
local f = redis.call('HGET', P .. 'entries', m)
if f then
  redis.call('SREM', jk(string.match(f, '^(%S+)')) .. ':entries', m)
  redis.call('HDEL', P .. 'entries', m)
end
return 1
)LUA");

// ARGV: 3 band, 4 entry, 5 consumer, 6 deliveries, 7 id, 8 error, 9 idle ms to set
const std::string kRelease = script(R"LUA(
local s = P .. 'q:' .. ARGV[3]
if not owned(s, ARGV[4], ARGV[5], ARGV[6]) then return 0 end
if ARGV[8] ~= '' then redis.call('HSET', jk(ARGV[7]), 'last_error', ARGV[8]) end
-- Hand it to a pseudo-consumer with an idle time past the visibility timeout: the next claim of any
-- worker takes it over at once (JUSTID: the takeover, not this hand-back, counts the delivery).
redis.call('XCLAIM', s, G, 'released', 0, ARGV[4], 'IDLE', ARGV[9], 'JUSTID')
return 1
)LUA");

// ARGV: 3 band, 4 entry, 5 consumer (who JUSTID-claimed it), 6 deliveries
const std::string kPoison = script(R"LUA(
local s = P .. 'q:' .. ARGV[3]
local eid = ARGV[4]
if not owned(s, eid, ARGV[5], nil) then return 0 end
local m = ARGV[3] .. ':' .. eid
local f = redis.call('HGET', P .. 'entries', m)
redis.call('XACK', s, G, eid)
redis.call('XDEL', s, eid)
redis.call('HDEL', P .. 'entries', m)
if not f then return 0 end
local id, first, count, tile = string.match(f, '^(%S+) (%S+) (%S+) ?(%S*)$')
local k = jk(id)
redis.call('SREM', k .. ':entries', m)
local st = redis.call('HGET', k, 'state')
local last = redis.call('HGET', k, 'last_error') or ''
local what = 'samples [' .. first .. ', ' .. string.format('%d', tonumber(first) + tonumber(count)) .. ')'
if tile ~= '' then what = what .. ' of tile ' .. tile end
local err = what .. ' were delivered ' .. ARGV[6] .. ' times without completing (the worker crashed, hung or failed)'
if last ~= '' then err = err .. '; last error: ' .. last end
redis.call('XADD', P .. 'dead', 'MAXLEN', '~', 10000, '*', 'job', id, 'band', ARGV[3], 'entry', eid,
  'first', first, 'count', count, 'tile', tile, 'deliveries', ARGV[6], 'error', err)
if st == 'queued' or st == 'running' then terminal(id, 'failed', err) end
return 1
)LUA");

// ARGV: 3 band, 4 entry, 5 visibility ms, 6 consumer allowed to give up its own claim ('' = none)
const std::string kReissue = script(R"LUA(
local m = ARGV[3] .. ':' .. ARGV[4]
local f = redis.call('HGET', P .. 'entries', m)
if not f then return 0 end
local s = P .. 'q:' .. ARGV[3]
if #redis.call('XRANGE', s, ARGV[4], ARGV[4]) > 0 and ARGV[6] == '' then return 0 end
local p = redis.call('XPENDING', s, G, ARGV[4], ARGV[4], 1)
if #p > 0 then
  -- A live owner still renders it from memory and may commit: leave it alone.
  if p[1][2] ~= ARGV[6] and tonumber(p[1][3]) < tonumber(ARGV[5]) then return 0 end
  redis.call('XACK', s, G, ARGV[4])
end
redis.call('XDEL', s, ARGV[4])
local id, first, count, tile = string.match(f, '^(%S+) (%S+) (%S+) ?(%S*)$')
local k = jk(id)
redis.call('HDEL', P .. 'entries', m)
redis.call('SREM', k .. ':entries', m)
local st = redis.call('HGET', k, 'state')
if st ~= 'queued' and st ~= 'running' then return 0 end
if tile ~= '' then
  if tonumber(redis.call('HGET', k .. ':tm', tile) or '0') ~= tonumber(first) then return 0 end
elseif redis.call('SISMEMBER', k .. ':done', first) == 1 then
  return 0
end
addEntry(ARGV[3], id, first, count, tile)
return 1
)LUA");

// ARGV: 3 id
const std::string kCancel = script(R"LUA(
local id = ARGV[3]
local k = jk(id)
local h = redis.call('HMGET', k, 'state', 'exclusive')
if not h[1] then return 'unknown' end
if h[1] == 'queued' then
  terminal(id, 'cancelled', 'cancelled before it started')
elseif h[1] == 'running' then
  redis.call('HSET', k, 'cancel', '1')
  redis.call('XADD', P .. 'cancels', 'MAXLEN', '~', 1000, '*', 'job', id)
  -- Split jobs end at once: their film is in Redis and every worker drops its range. A job held by a
  -- whole-job worker ends when that worker stops (it holds the best-so-far image).
  if not h[2] or h[2] == '' then terminal(id, 'cancelled', 'cancelled by request') end
end
return 'ok'
)LUA");

// ARGV: 3 id, 4 error
const std::string kFail = script(R"LUA(
local st = redis.call('HGET', jk(ARGV[3]), 'state')
if st ~= 'queued' and st ~= 'running' then return 0 end
terminal(ARGV[3], 'failed', ARGV[4])
return 1
)LUA");

// ARGV: 3 id
const std::string kCleanup = script(R"LUA(
local st = redis.call('HGET', jk(ARGV[3]), 'state')
if st == 'queued' or st == 'running' then return 0 end
cleanup(ARGV[3])
return 1
)LUA");

// ARGV: 3 id
const std::string kIssue = script(R"LUA(
return issue(ARGV[3])
)LUA");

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
  // Tiles x ranges for a frame of more than one tile (a smaller job is one tile: the whole-frame ranges
  // above, which merge in parallel). Like the ranges, the grid depends only on the job and the options.
  int tiles = 0;
  const TileGrid grid{stop.width, stop.height, options_.tile_px};
  if (!options_.spool.empty() && !stop.seconds && !stop.target_error && stop.trace && stop.width > 0 &&
      stop.height > 0 && grid.count() > 1)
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
                                                    "attempts", "cancel"};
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
                                                  "attempts", "cancel"};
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
  // In pieces: Redis copies a reply into the client's output buffer, so one GET of a 4K image (100 MB)
  // would double Redis's memory while it is sent. The pieces of a running tiled job may come from
  // different commits (a preview); a finished image no longer changes.
  constexpr long long kPiece = 4 << 20;
  std::string bytes;
  bytes.reserve(std::size_t(size));
  for (long long at = 0; at < size; at += kPiece) {
    const Reply piece = c.command({"GETRANGE", key, std::to_string(at), std::to_string(std::min(size, at + kPiece) - 1)});
    bytes += piece.asString();
  }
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
      if (target_error > 0 && error > target_error)
        eta = std::min(eta, per_spp * double(next) * ((error * error) / (target_error * target_error) - 1.0));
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
    report["error_estimate"] = error;
    nlohmann::json counters = nlohmann::json::object();
    for (const auto& [name, v] : c.command({"HGETALL", k + ":counters"}).asMap()) counters[name] = toInt(v);
    report["counters"] = counters;
    nlohmann::json conv = nlohmann::json::parse(str(9), nullptr, false);
    if (!conv.is_array()) conv = nlohmann::json::array();
    if (advanced) conv.push_back({{"spp", next}, {"seconds", elapsed}, {"error", error}});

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
