// The farm's Lua scripts: every change of a job's or a range's state in Redis is one of these, run
// atomically by EVALSHA (RedisPassScheduler runs them; the comments give each one's ARGV).
#include "server/jobs/redis/RedisScripts.h"

namespace lucent::server::redis_scripts {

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

}  // namespace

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
if st == 'queued' or st == 'running' then
  redis.call('HSET', k, 'error_code', 'attempts_exhausted')
  terminal(id, 'failed', err)
end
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

}  // namespace lucent::server::redis_scripts
