// Tiled jobs (issue 15): a job of more than one tile is split into tiles x sample ranges; a unit renders
// one range of one tile on top of the tile's film from the spool. The fault cases of docs/scale-out.md on
// this split, with the real renderer on a small frame of small tiles (40x24 in tiles of 16: 6 tiles, 4
// ranges of 2 spp): the image is the bits of one session rendering the whole frame, on any number of
// workers, after a reclaim, across a Redis restart; a late commit is refused; a poison tile-range fails
// the job into the dead letters.
#include <catch2/catch.hpp>

#include <chrono>
#include <cstring>
#include <limits>
#include <filesystem>
#include <fstream>
#include <nlohmann/json.hpp>
#include <thread>

#include "renderer/denoise/Denoiser.h"
#include "renderer/render/Render.h"
#include "renderer/scene/SceneParser.h"
#include "server/jobs/redis/RedisPassWorker.h"
#include "server/jobs/StorageHealth.h"
#include "server/jobs/redis/RedisQueue.h"
#include "tests/support/Tmpfs.h"
#include "tests/redis/RedisServerFixture.h"
#include "tests/redis/SmallScene.h"

using namespace lucent;
using namespace lucent::server;
using namespace std::chrono_literals;
using json = nlohmann::json;

namespace {

const std::string kScene = test::smallScene(40, 24, 8, 11);

std::shared_ptr<const SceneDesc> scene(int threads) {
  auto d = std::make_shared<SceneDesc>(parseScene(kScene, ParseOptions{}));
  d->render.threads = threads;
  return d;
}

// The whole frame rendered by one session, as the preview image a tiled job must end with.
std::string referenceImage() {
  RenderSession s(scene(1));
  Counters c;
  REQUIRE(s.renderSamples(0, 8, StopToken(), c));
  return RedisPassScheduler::encodeLiveImage(s.film().resolve());
}

// A session renderer that can be slowed down or made to fail on one tile.
class TestRenderer : public RangeRenderer {
public:
  TestRenderer(std::unique_ptr<RangeRenderer> inner, std::chrono::milliseconds delay, int failing_tile)
      : inner_(std::move(inner)), delay_(delay), failing_(failing_tile) {}
  bool render(std::uint64_t first, std::uint32_t count, const StopToken& stop, Film& out, Counters& c) override {
    return inner_->render(first, count, stop, out, c);
  }
  bool renderTile(const Tile& rect, std::uint64_t first, std::uint32_t count, const StopToken& stop, Film& tile,
                  Counters& c) override {
    if (failing_ >= 0 && rect.x0 == (failing_ % 3) * 16 && rect.y0 == (failing_ / 3) * 16)
      throw std::runtime_error("tile " + std::to_string(failing_) + " crashes its renderer");
    std::this_thread::sleep_for(delay_);
    return inner_->renderTile(rect, first, count, stop, tile, c);
  }
  Film makeFilm(int width, int height) override { return inner_->makeFilm(width, height); }

private:
  std::unique_ptr<RangeRenderer> inner_;
  std::chrono::milliseconds delay_;
  int failing_;
};

RangeRendererFactory testFactory(std::chrono::milliseconds delay = 0ms, int failing_tile = -1) {
  return [=](const std::string& scene) {
    return std::make_unique<TestRenderer>(sessionRendererFactory(ParseOptions{}, 1)(scene), delay, failing_tile);
  };
}

struct Spool {
  std::filesystem::path dir;
  Spool() {
    dir = std::filesystem::temp_directory_path() / ("lucent-spool-" + std::to_string(test::freeLoopbackPort()));
    std::filesystem::create_directories(dir);
  }
  ~Spool() {
    std::error_code ec;
    std::filesystem::remove_all(dir, ec);
  }
};

RedisQueueOptions options(const test::RedisServer& server, const Spool& spool, const std::string& prefix) {
  // Small tiles and 2-spp ranges of a 40x24, 8-spp frame: 6 tiles x 4 ranges.
  return RedisQueueOptions{.client = server.clientOptions(), .prefix = prefix, .visibility_timeout = 400ms,
                           .max_deliveries = 3, .ranges_per_job = 4, .min_range_spp = 1,
                           .spool = spool.dir.string(), .tile_px = 16, .block = 50ms};
}

// A Redis, a spool and one submitted tiled job (kScene), with a client and a scheduler of its own.
struct TiledJob {
  test::RedisServer server;
  Spool spool;
  RedisQueueOptions o;
  RedisQueue q;
  redis::RedisClient c;
  RedisPassScheduler s;
  JobRecord job;
  explicit TiledJob(const std::string& prefix)
      : o(options(server, spool, prefix)), q(o), c(o.client), s(o), job(q.submit(kScene, 0, "path", "{}")) {}
};

const char* const kNames[] = {"w0", "w1", "w2"};  // (literals: GCC 12 warns falsely on "w" + to_string)

PassWorkerOptions workerOptions(const std::string& name, RangeRendererFactory factory = testFactory()) {
  PassWorkerOptions w;
  w.name = name;
  w.factory = std::move(factory);
  w.sweep_interval = 100ms;
  w.watch_interval = 20ms;
  return w;
}

bool waitDone(RedisQueue& q, const std::string& id, std::chrono::seconds timeout) {
  const auto deadline = std::chrono::steady_clock::now() + timeout;
  while (std::chrono::steady_clock::now() < deadline) {
    try {
      if (isTerminal(q.get(id)->state)) return true;
    } catch (const QueueUnavailable&) {
    }
    std::this_thread::sleep_for(20ms);
  }
  return false;
}

// Runs `workers` workers until the job ends; returns them stopped.
std::vector<std::unique_ptr<RedisPassWorker>> runWorkers(const RedisQueueOptions& o, int workers, RedisQueue& q,
                                                         const std::string& id,
                                                         const RangeRendererFactory& factory = testFactory()) {
  std::vector<std::unique_ptr<RedisPassWorker>> ws;
  for (int i = 0; i < workers; ++i)
    ws.push_back(std::make_unique<RedisPassWorker>(o, workerOptions(kNames[i], factory)));
  for (auto& w : ws) w->start();
  REQUIRE(waitDone(q, id, 60s));
  for (auto& w : ws) w->stop();
  for (auto& w : ws) w->join();
  return ws;
}

// The job's image as the API reads it (RedisPassScheduler::latestImage: final tiles a restarted Redis
// lost are restored from their compressed copies).
std::string imageOf(redis::RedisClient& c, RedisPassScheduler& s, const std::string& id) {
  const auto live = s.latestImage(c, id);
  return live ? RedisPassScheduler::encodeLiveImage(*live->image) : std::string();
}

// Everything Redis's append-only files hold (Redis 7: DIR/appendonlydir/*).
std::string aofBytes(const test::RedisServer& server) {
  std::string all;
  for (const auto& e : std::filesystem::recursive_directory_iterator(server.dir())) {
    if (!e.is_regular_file() || e.path().string().find("appendonly") == std::string::npos) continue;
    std::ifstream in(e.path(), std::ios::binary);
    all.append(std::istreambuf_iterator<char>(in), std::istreambuf_iterator<char>());
  }
  return all;
}

// Renders a claimed first-range unit with a fresh session and commits it.
CommitResult renderAndCommit(RedisPassScheduler& s, redis::RedisClient& c, const RangeTask& t) {
  REQUIRE(t.tile >= 0);
  REQUIRE(t.first == 0);
  const auto grid = s.tileGrid(c, t.job);
  REQUIRE(grid);
  const Tile r = grid->rect(t.tile);
  RenderSession session(scene(1));
  Film film(r.x1 - r.x0, r.y1 - r.y0);
  Counters counters;
  REQUIRE(session.renderRect(r, t.first, t.count, StopToken(), counters, film));
  std::vector<float> rgb(3 * std::size_t(film.width()) * std::size_t(film.height()));
  film.resolveRows(0, film.height(), rgb.data());
  const double e = film.errorEstimate();
  return s.commitTile(c, t, *grid, e * e, rgb, counters);
}

}  // namespace

TEST_CASE("tiles: rects rendered apart, range on top of range, give the whole-frame session's bits",
          "[redis][tiles]") {
  RenderSession whole(scene(2));
  Counters c;
  REQUIRE(whole.renderSamples(0, 8, StopToken(), c));
  const Film& ref = whole.film();
  const TileGrid grid{40, 24, 16};
  REQUIRE(grid.count() == 6);
  RenderSession parts(scene(1));
  for (int t = 0; t < grid.count(); ++t) {
    const Tile r = grid.rect(t);
    Film film(r.x1 - r.x0, r.y1 - r.y0);
    for (std::uint64_t first = 0; first < 8; first += 2) {
      REQUIRE(parts.renderRect(r, first, 2, StopToken(), c, film));
      film = Film::deserialize(film.serialize());  // through the spool between ranges
    }
    for (int y = r.y0; y < r.y1; ++y)
      for (int x = r.x0; x < r.x1; ++x) {
        const auto a = film.pixel(x - r.x0, y - r.y0), b = ref.pixel(x, y);
        REQUIRE(a.n == 8);
        REQUIRE(a.n == b.n);
        REQUIRE((a.sum.x == b.sum.x && a.sum.y == b.sum.y && a.sum.z == b.sum.z));
        const auto oa = film.octaveState(x - r.x0, y - r.y0), ob = ref.octaveState(x, y);
        REQUIRE((oa.live == ob.live && oa.prefixCount == ob.prefixCount && oa.prefixMean.x == ob.prefixMean.x));
      }
    CHECK(std::isfinite(film.errorEstimate()));
  }
  CHECK(ref.errorEstimate() > 0);  // a real, noisy render
  Film outside(41, 8);
  CHECK_THROWS(parts.renderRect({0, 0, 41, 8}, 0, 1, StopToken(), c, outside));  // wider than the frame
}

TEST_CASE("tiled job: 1 and 3 workers give the same bits, a whole-frame session's", "[redis][tiles]") {
  test::RedisServer server;
  Spool spool;
  const std::string reference = referenceImage();
  std::string images[2];
  for (int run = 0; run < 2; ++run) {
    auto o = options(server, spool, run ? "three:" : "one:");
    o.visibility_timeout = 30s;  // a clean run: no claim may expire, however slow the machine (ASan, CI)
    RedisQueue q(o);
    redis::RedisClient c(o.client);
    const auto job = q.submit(kScene, 0, "path", "{}");
    const auto grid = q.scheduler().tileGrid(c, job.id);
    REQUIRE(grid);
    CHECK(grid->count() == 6);
    // The first range of every tile is queued at once: the whole frame at low spp first.
    CHECK(c.command({"XLEN", q.scheduler().streamKey("0")}).asInteger() == 6);
    const auto ws = runWorkers(o, run ? 3 : 1, q, job.id);
    if (!run) {  // where the worker's CPU went (the worker_cpu log line), every phase it ran counted
      const auto& st = ws[0]->stats();
      CHECK(st.ranges == 24);
      CHECK(st.cpu_render_us > 0);
      CHECK(st.cpu_store_us > 0);
      CHECK(st.cpu_commit_us > 0);
    }
    // Every unit rendered exactly once across the workers (no duplicate work hidden by identical bits: a
    // unit rendered twice would cost its CPU twice and show as a stale or duplicate commit).
    std::uint64_t rendered = 0, committed = 0, wasted = 0;
    for (const auto& w : ws) {
      rendered += w->stats().ranges;
      committed += w->stats().committed;
      wasted += w->stats().stale + w->stats().duplicates + w->stats().dropped + w->stats().reclaimed;
    }
    CHECK(rendered == 24);
    CHECK(committed == 24);
    CHECK(wasted == 0);
    const auto rec = q.get(job.id);
    REQUIRE(rec->state == JobState::Done);
    images[run] = imageOf(c, q.scheduler(), job.id);
    const json report = json::parse(rec->report);
    CHECK(report["progress"]["spp"] == 8);
    CHECK(report["counters"]["samples"] == 40 * 24 * 8);
    const json conv = json::parse(rec->convergence);
    REQUIRE(conv.size() == 4);  // one point per range end that every tile reached
    for (std::size_t i = 0; i < conv.size(); ++i) CHECK(conv[i]["spp"] == 2 * (i + 1));
    CHECK(conv[3]["error"].get<double>() > 0);
    CHECK(conv[3]["error"].get<double>() < conv[0]["error"].get<double>());
    // Image events in spp order, each for the whole frame.
    std::vector<int> spps;
    const auto events = c.command({"XRANGE", q.scheduler().eventsKey(job.id), "-", "+"});
    for (const auto& e : events.asArray()) {
      const auto f = e[1].asMap();
      if (f.at("type") == "image") spps.push_back(json::parse(f.at("data"))["spp"].get<int>());
    }
    CHECK(spps == std::vector<int>{2, 4, 6, 8});
    // Nothing of the films in Redis, and the job's spool folder removed.
    CHECK(c.command({"EXISTS", q.scheduler().jobKey(job.id) + ":film"}).asInteger() == 0);
    CHECK(c.command({"EXISTS", q.scheduler().jobKey(job.id) + ":tm"}).asInteger() == 0);
    CHECK_FALSE(std::filesystem::exists(q.scheduler().spoolDir(job.id)));
  }
  CHECK(images[0] == reference);
  CHECK(images[1] == reference);
}

TEST_CASE("tiled worker_kill9_midtile: a dead worker's tile-range is reclaimed, the image the same",
          "[redis][tiles]") {
  TiledJob f("k:");
  const auto& o = f.o;
  const auto& job = f.job;
  auto& q = f.q;
  auto& c = f.c;
  auto& s = f.s;
  const auto dead = s.claim(c, "dead-worker", 0ms);  // claims a unit and dies: no commit, no heartbeat
  REQUIRE(dead);
  REQUIRE(dead->tile == 0);
  REQUIRE(s.start(c, *dead) == JobState::Running);
  const auto ws = runWorkers(o, 2, q, job.id);
  const auto rec = q.get(job.id);
  CHECK(rec->state == JobState::Done);
  CHECK(rec->attempts >= 2);
  CHECK(ws[0]->stats().reclaimed + ws[1]->stats().reclaimed >= 1);
  CHECK(c.command({"HGET", s.jobKey(job.id), "completions"}).asString() == "1");
  CHECK(imageOf(c, s, job.id) == referenceImage());
}

TEST_CASE("tiled slow_worker_fencing: a tile-range committed after its reclaim is refused", "[redis][tiles]") {
  test::RedisServer server;
  Spool spool;
  const auto o = options(server, spool, "f:");
  RedisQueue q(o);
  redis::RedisClient ca(o.client), cb(o.client);
  RedisPassScheduler sa(o), sb(o);
  const auto job = q.submit(kScene, 0, "path", "{}");
  const auto ta = sa.claim(ca, "slow", 0ms);
  REQUIRE(ta);
  sa.start(ca, *ta);
  std::this_thread::sleep_for(o.visibility_timeout + 100ms);
  const auto tb = sb.claim(cb, "peer", 0ms);
  REQUIRE(tb);
  CHECK(tb->entry == ta->entry);
  CHECK(tb->tile == ta->tile);
  CHECK(tb->deliveries == 2);
  CHECK(renderAndCommit(sb, cb, *tb) == CommitResult::Committed);
  CHECK(renderAndCommit(sa, ca, *ta) == CommitResult::Stale);  // woke up too late: fenced
  CHECK(ca.command({"HGET", sa.jobKey(job.id) + ":tm", std::to_string(ta->tile)}).asString() == "2");
  // The tile's next range was issued once, by the commit that counted.
  int next = 0;
  const auto entries = ca.command({"XRANGE", sa.streamKey("0"), "-", "+"});
  for (const auto& e : entries.asArray()) {
    const auto f = e[1].asMap();
    if (f.at("tile") == std::to_string(ta->tile) && f.at("first") == "2") ++next;
  }
  CHECK(next == 1);
}

TEST_CASE("tiled redis_restart_recovery: Redis SIGKILLed mid-job, the job completes with the same bits",
          "[redis][tiles]") {
  test::RedisServer server;
  Spool spool;
  auto o = options(server, spool, "r:");
  o.visibility_timeout = 800ms;
  RedisQueue q(o);
  const auto job = q.submit(kScene, 0, "path", "{}");  // 24 units of >= 40 ms on 2 workers
  std::vector<std::unique_ptr<RedisPassWorker>> ws;
  for (int i = 0; i < 2; ++i)
    ws.push_back(std::make_unique<RedisPassWorker>(o, workerOptions(kNames[i], testFactory(40ms))));
  for (auto& w : ws) w->start();
  const auto deadline = std::chrono::steady_clock::now() + 20s;
  while (ws[0]->stats().committed + ws[1]->stats().committed < 4 && std::chrono::steady_clock::now() < deadline)
    std::this_thread::sleep_for(10ms);
  REQUIRE(ws[0]->stats().committed + ws[1]->stats().committed >= 4);
  server.kill9();
  CHECK_THROWS_AS(q.get(job.id), QueueUnavailable);
  std::this_thread::sleep_for(300ms);
  server.start();
  REQUIRE(waitDone(q, job.id, 40s));
  for (auto& w : ws) w->stop();
  for (auto& w : ws) w->join();
  redis::RedisClient c(o.client);
  CHECK(q.get(job.id)->state == JobState::Done);
  CHECK(ws[0]->stats().redis_errors + ws[1]->stats().redis_errors >= 1);
  // The final pixels of every tile were logged to the AOF: the image survives the restart bit for bit.
  CHECK(imageOf(c, q.scheduler(), job.id) == referenceImage());
}

TEST_CASE("tiled poison_job_dead_letter: a tile-range failing on every delivery fails the job", "[redis][tiles]") {
  test::RedisServer server;
  Spool spool;
  auto o = options(server, spool, "p:");
  o.visibility_timeout = 200ms;
  RedisQueue q(o);
  redis::RedisClient c(o.client);
  const auto job = q.submit(kScene, 0, "path", "{}");
  runWorkers(o, 2, q, job.id, testFactory(0ms, 2));
  const auto rec = q.get(job.id);
  CHECK(rec->state == JobState::Failed);
  CHECK(rec->error.find("of tile 2 were delivered 3 times") != std::string::npos);
  CHECK(rec->error.find("crashes its renderer") != std::string::npos);
  const auto dead = c.command({"XRANGE", q.scheduler().deadKey(), "-", "+"});
  REQUIRE(dead.size() == 1);
  CHECK(dead[0][1].asMap().at("tile") == "2");
  CHECK(dead[0][1].asMap().at("deliveries") == "3");
}

TEST_CASE("tiled cancel_running_job: cancelled at once, units withdrawn, the spool folder removed", "[redis][tiles]") {
  test::RedisServer server;
  Spool spool;
  const auto o = options(server, spool, "c:");
  RedisQueue q(o);
  redis::RedisClient c(o.client);
  const auto job = q.submit(kScene, 0, "path", "{}");
  RedisPassWorker w(o, workerOptions("w0", testFactory(50ms)));
  w.start();
  const auto deadline = std::chrono::steady_clock::now() + 20s;
  while (w.stats().committed < 2 && std::chrono::steady_clock::now() < deadline) std::this_thread::sleep_for(5ms);
  REQUIRE(w.stats().committed >= 2);
  REQUIRE(std::filesystem::exists(q.scheduler().spoolDir(job.id)));
  const auto rec = q.cancel(job.id);
  REQUIRE(rec);
  CHECK(rec->state == JobState::Cancelled);
  // Its units are withdrawn (the streams hold nothing of it) and the sweep removes its tile films.
  CHECK(c.command({"SCARD", q.scheduler().jobKey(job.id) + ":entries"}).asInteger() == 0);
  CHECK(c.command({"XLEN", q.scheduler().streamKey("0")}).asInteger() == 0);
  const auto gone = std::chrono::steady_clock::now() + 10s;
  while (std::filesystem::exists(q.scheduler().spoolDir(job.id)) && std::chrono::steady_clock::now() < gone)
    std::this_thread::sleep_for(20ms);
  CHECK_FALSE(std::filesystem::exists(q.scheduler().spoolDir(job.id)));
  const std::uint64_t committed = w.stats().committed;
  std::this_thread::sleep_for(200ms);
  CHECK(w.stats().committed == committed);  // nothing of the job is rendered any more
  w.stop();
  w.join();
  CHECK(q.get(job.id)->state == JobState::Cancelled);
}

TEST_CASE("tile pixels: the compressed durable form gives the floats back bit for bit", "[redis][tiles]") {
  std::vector<float> rgb = {0.0f, -0.0f, 1.0f, 0.1f, 1e-40f, -3.0e38f, std::numeric_limits<float>::infinity(),
                            std::numeric_limits<float>::quiet_NaN(), 2.0f};
  for (int i = 0; i < 3000; ++i) rgb.push_back(0.25f + 1e-3f * float((i * 7919) % 1013));
  const std::string packed = RedisPassScheduler::encodeTilePixels(rgb);
  CHECK(packed.size() < rgb.size() * sizeof(float) / 2);
  const std::vector<float> back = RedisPassScheduler::decodeTilePixels(packed);
  REQUIRE(back.size() == rgb.size());
  CHECK(std::memcmp(back.data(), rgb.data(), rgb.size() * sizeof(float)) == 0);
  CHECK(RedisPassScheduler::decodeTilePixels(RedisPassScheduler::encodeTilePixels({})).empty());
  CHECK_THROWS(RedisPassScheduler::decodeTilePixels(packed.substr(0, packed.size() / 2)));
}

TEST_CASE("tiled aof_compressed_final: the AOF holds no raw pixels - a Redis restarted after the job restores "
          "the image bit for bit", "[redis][tiles]") {
  TiledJob f("a:");
  auto& q = f.q;
  auto& c = f.c;
  auto& s = f.s;
  const auto& job = f.job;
  runWorkers(f.o, 1, q, job.id);
  REQUIRE(q.get(job.id)->state == JobState::Done);
  const std::string reference = referenceImage();
  REQUIRE(imageOf(c, s, job.id) == reference);
  // The final pixels are kept once per tile, compressed; not a row of raw floats is in the AOF.
  const std::string k = s.jobKey(job.id);
  REQUIRE(c.command({"HLEN", k + ":fin"}).asInteger() == 6);
  const std::string aof = aofBytes(f.server);
  REQUIRE(aof.size() > 0);
  const TileGrid grid{40, 24, 16};
  for (int t = 0; t < grid.count(); ++t) {
    const Tile r = grid.rect(t);
    const std::size_t w = std::size_t(r.x1 - r.x0);
    const std::vector<float> fin = RedisPassScheduler::decodeTilePixels(c.command({"HGET", k + ":fin", std::to_string(t)}).asString());
    REQUIRE(fin.size() == 3 * w * std::size_t(r.y1 - r.y0));
    for (int y = r.y0; y < r.y1; ++y) {
      const std::string row = reference.substr(12 + (std::size_t(y) * 40 + std::size_t(r.x0)) * 12, w * 12);
      CHECK(std::memcmp(row.data(), fin.data() + 3 * w * std::size_t(y - r.y0), row.size()) == 0);
      CHECK(aof.find(row) == std::string::npos);
    }
  }
  // The preview is not logged: after a restart only the compressed tiles are back, and the first read
  // puts them into the image again.
  f.server.kill9();
  f.server.start();
  redis::RedisClient c2(f.o.client);
  CHECK(c2.command({"EXISTS", k + ":img"}).asInteger() == 0);
  CHECK(imageOf(c2, s, job.id) == reference);
  CHECK(c2.command({"SCARD", k + ":imgfin"}).asInteger() == 6);
  CHECK(imageOf(c2, s, job.id) == reference);
}

TEST_CASE("tiled farm denoise: each tile denoised in a window of its neighbours gives the whole frame's NFOR",
          "[redis][tiles][denoise]") {
  std::string sceneText = kScene;
  sceneText.replace(sceneText.find(R"("render": {)"), 11, R"("render": {"denoise": true, )");
  test::RedisServer server;
  Spool spool;
  auto o = options(server, spool, "dn:");
  o.visibility_timeout = 30s;
  RedisQueue q(o);
  redis::RedisClient c(o.client);
  const auto job = q.submit(sceneText, 0, "path", R"({"plan": {"denoise": {"enabled": true}}})");
  REQUIRE(q.scheduler().tileGrid(c, job.id));
  runWorkers(o, 2, q, job.id);
  INFO(q.get(job.id)->error);
  REQUIRE(q.get(job.id)->state == JobState::Done);
  // The whole frame in one session (the tiles' films are its bits), denoised at once.
  auto whole = std::make_shared<SceneDesc>(parseScene(sceneText, ParseOptions{}));
  whole->render.threads = 1;
  RenderSession s(whole);
  Counters counters;
  REQUIRE(s.renderSamples(0, 8, StopToken(), counters));
  REQUIRE(s.film().keepsFeatures());
  Image expected;
  Denoiser(1).denoise(s.film(), expected);
  const auto denoised = q.latestDenoisedImage(job.id);
  REQUIRE(denoised);
  REQUIRE(denoised->image->width == 40);
  REQUIRE(denoised->image->rgb.size() == expected.rgb.size());
  // Against the whole frame's NFOR: far closer than the raw image is (the tiles' films are the whole
  // frame's bits; the windows differ from the frame in the error model each takes from its tile).
  const Image raw = s.film().resolve();
  auto rel = [&](const Image& a) {
    double sum = 0.0;
    for (std::size_t i = 0; i < expected.rgb.size(); ++i) {
      const double d = double(a.rgb[i]) - double(expected.rgb[i]);
      sum += d * d / (double(expected.rgb[i]) * double(expected.rgb[i]) + 0.01);
    }
    return std::sqrt(sum / double(expected.rgb.size()));
  };
  const double eTiled = rel(*denoised->image), eRaw = rel(raw);
  INFO("tiled vs whole-frame NFOR " << eTiled << ", raw " << eRaw);
  CHECK(eTiled < 0.25 * eRaw);
  // Durable, compressed (tiled jobs keep no raw pixels in Redis).
  CHECK(c.command({"EXISTS", q.scheduler().jobKey(job.id) + ":dimgz"}).asInteger() == 1);
  CHECK(json::parse(q.get(job.id)->report)["denoised_error_estimate"].is_number());
}

TEST_CASE("tiled spool_full: a unit whose film the spool refuses is held, not redelivered - the job completes "
          "with the same bits once space is back",
          "[redis][tiles][storage]") {
  test::Tmpfs fs(256u << 10);
  if (!fs.mounted()) {
    WARN(fs.why());
    return;
  }
  test::RedisServer server;
  Spool unused;
  auto o = options(server, unused, "s:");
  o.spool = fs.path().string();
  RedisQueue q(o);
  redis::RedisClient c(o.client);
  const auto job = q.submit(kScene, 0, "path", "{}");
  Logger log(LogLevel::Off);
  StorageHealthOptions so;
  so.root = fs.path();
  so.probe_interval = 0ms;
  StorageHealth health(log, so);
  fs.fill();
  // w0 obeys its storage health's gate; w1 has none: both hold the unit whose film they cannot store,
  // heartbeating it, so neither takes the other's over (the visibility timeout is 400 ms).
  auto o0 = workerOptions("w0");
  o0.storage = &health;
  RedisPassWorker w0(o, o0), w1(o, workerOptions("w1"));
  w0.start();
  w1.start();
  const auto until = [](auto pred, std::chrono::seconds timeout) {
    for (auto end = std::chrono::steady_clock::now() + timeout; std::chrono::steady_clock::now() < end;) {
      if (pred()) return true;
      std::this_thread::sleep_for(20ms);
    }
    return false;
  };
  REQUIRE(until([&] { return health.failing(StorageArea::Spool); }, 20s));
  REQUIRE(until([&] { return q.remoteStorageFailures().size() == 2; }, 10s));
  CHECK(q.remoteStorageFailures()[0].find("spool disk_full") != std::string::npos);
  std::this_thread::sleep_for(1500ms);
  CHECK(q.get(job.id)->state == JobState::Running);
  fs.release();
  REQUIRE(waitDone(q, job.id, 60s));
  w0.stop();
  w1.stop();
  w0.join();
  w1.join();
  CHECK(q.get(job.id)->state == JobState::Done);
  CHECK(imageOf(c, q.scheduler(), job.id) == referenceImage());
  CHECK(c.command({"XLEN", q.scheduler().deadKey()}).asInteger() == 0);
  CHECK(w0.stats().reclaimed + w1.stats().reclaimed == 0);
  CHECK_FALSE(health.failing(StorageArea::Spool));
  CHECK(q.remoteStorageFailures().empty());
}
