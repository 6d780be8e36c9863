// The Redis queue against a real redis-server (TESTS.md rows worker_kill9_midjob, poison_job_dead_letter,
// slow_worker_fencing, stream_trim_pending, redis_restart_recovery), with a deterministic fake renderer
// so that the scheduling logic is tested apart from the renderer. The fake renderer, like the real one,
// is a pure function of (seed, pixel, sample index): ranges merged in range order give the same bits.
#include <catch2/catch.hpp>

#include <nlohmann/json.hpp>

#include <atomic>
#include <chrono>
#include <cmath>
#include <mutex>
#include <random>
#include <set>
#include <thread>

#include "server/jobs/redis/RedisPassWorker.h"
#include "server/jobs/redis/RedisQueue.h"
#include "tests/redis/RedisServerFixture.h"

using namespace lucent;
using namespace lucent::server;
using namespace std::chrono_literals;
using json = nlohmann::json;

namespace {

struct FakeScene {
  int width = 8, height = 4;
  std::uint64_t seed = 1;
  int ms_per_range = 0;        // simulated render time
  int jitter_ms = 0;           // random extra time (so workers finish ranges out of order)
  std::string throws;          // every render throws this
};

FakeScene parseFake(const std::string& text) {
  const json j = json::parse(text);
  FakeScene s;
  s.width = j["film"]["width"];
  s.height = j["film"]["height"];
  s.seed = j["render"]["seed"];
  if (j.contains("fake")) {
    s.ms_per_range = j["fake"].value("ms", 0);
    s.jitter_ms = j["fake"].value("jitter", 0);
    s.throws = j["fake"].value("throw", "");
  }
  return s;
}

std::string fakeScene(int spp, std::uint64_t seed, int ms = 0, int jitter = 0, const std::string& throws = "") {
  json j = {{"film", {{"width", 8}, {"height", 4}}}, {"render", {{"spp", spp}, {"seed", seed}}},
            {"fake", {{"ms", ms}, {"jitter", jitter}, {"throw", throws}}}};
  return j.dump();
}

std::uint64_t mix(std::uint64_t x) {
  x += 0x9e3779b97f4a7c15ull;
  x = (x ^ (x >> 30)) * 0xbf58476d1ce4e5b9ull;
  x = (x ^ (x >> 27)) * 0x94d049bb133111ebull;
  return x ^ (x >> 31);
}

class FakeRenderer : public RangeRenderer {
public:
  explicit FakeRenderer(FakeScene s) : s_(std::move(s)), rng_(std::random_device{}()) {}
  bool render(std::uint64_t first, std::uint32_t count, const StopToken& stop, Film& out, Counters& counters) override {
    if (!s_.throws.empty()) throw std::runtime_error(s_.throws);
    const int ms = s_.ms_per_range + (s_.jitter_ms > 0 ? int(rng_() % unsigned(s_.jitter_ms)) : 0);
    const auto until = std::chrono::steady_clock::now() + std::chrono::milliseconds(ms);
    while (std::chrono::steady_clock::now() < until) {
      if (stop.stopRequested()) return false;
      std::this_thread::sleep_for(2ms);
    }
    Film f(s_.width, s_.height);
    for (std::uint64_t i = first; i < first + count; ++i)
      for (int y = 0; y < s_.height; ++y)
        for (int x = 0; x < s_.width; ++x) {
          const std::uint64_t h = mix(s_.seed * 1000003u ^ mix(i * 7919u + std::uint64_t(y * s_.width + x)));
          // Values spanning several binades, so that the order of additions shows in the bits.
          const float v = float(double(h >> 11) * 0x1.0p-53 * std::exp2(double(h % 7)));
          f.addSample(x, y, Color(v, v * 0.25f, 1.f / (1.f + v)));
        }
    counters.add(Counters::samples, std::uint64_t(count) * s_.width * s_.height);
    out = std::move(f);
    return true;
  }

private:
  FakeScene s_;
  std::mt19937 rng_;
};

RangeRendererFactory fakeFactory() {
  return [](const std::string& scene) { return std::make_unique<FakeRenderer>(parseFake(scene)); };
}

RedisQueueOptions options(const test::RedisServer& server, const std::string& prefix = "t:") {
  RedisQueueOptions o;
  o.client = server.clientOptions();
  o.prefix = prefix;
  o.visibility_timeout = 400ms;
  o.max_deliveries = 3;
  o.ranges_per_job = 4;
  o.min_range_spp = 1;  // these tests want many small ranges of tiny fake jobs
  o.block = 50ms;
  o.min_priority = -2;
  o.max_priority = 2;
  o.pool_size = 4;
  return o;
}

PassWorkerOptions workerOptions(const std::string& name) {
  PassWorkerOptions w;
  w.name = name;
  w.factory = fakeFactory();
  w.sweep_interval = 100ms;
  w.watch_interval = 20ms;
  return w;
}

// Renders one claimed range with the fake renderer and commits it.
CommitResult renderAndCommit(RedisPassScheduler& s, redis::RedisClient& c, const RangeTask& t, const std::string& scene) {
  FakeRenderer r(parseFake(scene));
  Film film;
  Counters counters;
  REQUIRE(r.render(t.first, t.count, StopToken(), film, counters));
  return s.commit(c, t, film.serialize(), counters);
}

bool waitFor(const std::function<bool()>& pred, std::chrono::milliseconds timeout) {
  const auto deadline = std::chrono::steady_clock::now() + timeout;
  while (std::chrono::steady_clock::now() < deadline) {
    if (pred()) return true;
    std::this_thread::sleep_for(20ms);
  }
  return pred();
}

bool allTerminal(JobQueue& q, const std::vector<std::string>& ids) {
  for (const auto& id : ids) {
    auto r = q.get(id);
    if (!r || !isTerminal(r->state)) return false;
  }
  return true;
}

std::string filmOf(redis::RedisClient& c, const RedisPassScheduler& s, const std::string& id) {
  const auto r = c.command({"GET", s.jobKey(id) + ":film"});
  return r.isNil() ? std::string() : r.asString();
}

long long completionsOf(redis::RedisClient& c, const RedisPassScheduler& s, const std::string& id) {
  return c.command({"HGET", s.jobKey(id), "completions"}).asInteger();
}

// Renders `scene` with one worker under its own prefix and returns the merged film bytes.
std::string referenceFilm(const test::RedisServer& server, const std::string& scene, const std::string& prefix) {
  auto o = options(server, prefix);
  RedisQueue q(o);
  const auto rec = q.submit(scene, 0, "path", "{}");
  RedisPassWorker w(o, workerOptions("ref"));
  w.start();
  REQUIRE(waitFor([&] { return allTerminal(q, {rec.id}); }, 20s));
  w.stop();
  w.join();
  REQUIRE(q.get(rec.id)->state == JobState::Done);
  redis::RedisClient c(o.client);
  return filmOf(c, q.scheduler(), rec.id);
}

}  // namespace

TEST_CASE("redis queue: priority order, FIFO within a priority, each job done once", "[redis][queue]") {
  test::RedisServer server;
  const auto o = options(server);
  RedisQueue q(o);
  redis::RedisClient c(o.client);
  RedisPassScheduler s(o);
  const auto a = q.submit(fakeScene(4, 1), 0, "path", R"({"plan":{"effects":[],"skipped":[]}})");
  const auto b = q.submit(fakeScene(4, 2), 2, "path", "{}");
  const auto cc = q.submit(fakeScene(4, 3), 0, "path", "{}");
  const auto d = q.submit(fakeScene(4, 4), -1, "path", "{}");
  CHECK(a.id.size() == 16);
  CHECK(q.get(a.id)->state == JobState::Queued);
  CHECK(q.queuedCount() == 4);
  CHECK(q.list(10).front().id == d.id);  // newest first
  {
    // Paging by cursor: the two newest, then the two after the last of them; an unknown cursor throws.
    const auto first = q.list(2);
    REQUIRE(first.size() == 2);
    CHECK((first[0].id == d.id && first[1].id == cc.id));
    const auto second = q.list(2, first[1].id);
    REQUIRE(second.size() == 2);
    CHECK((second[0].id == b.id && second[1].id == a.id));
    CHECK(q.list(2, a.id).empty());
    CHECK_THROWS_AS(q.list(2, "0000000000000000"), UnknownCursor);
  }

  std::vector<std::string> order;
  while (auto t = s.claim(c, "w1", 0ms)) {
    REQUIRE(s.start(c, *t) == JobState::Running);
    order.push_back(t->job);
    const auto rec = q.get(t->job);
    REQUIRE(renderAndCommit(s, c, *t, rec->scene) == CommitResult::Committed);
    s.merge(c, t->job);
  }
  const std::vector<std::string> expected = {b.id, b.id, b.id, b.id, a.id, a.id, a.id, a.id,
                                             cc.id, cc.id, cc.id, cc.id, d.id, d.id, d.id, d.id};
  CHECK(order == expected);
  for (const auto& id : {a.id, b.id, cc.id, d.id}) {
    const auto r = q.get(id);
    CHECK(r->state == JobState::Done);
    CHECK(completionsOf(c, s, id) == 1);
    const json rep = json::parse(r->report);
    CHECK(rep["progress"]["spp"] == 4);
    CHECK(rep["counters"]["samples"] == 4 * 32);
    CHECK(json::parse(r->convergence).size() == 4);  // one point per merged range
    const auto img = q.latestImage(id);
    REQUIRE(img);
    CHECK(img->spp == 4);
    CHECK(img->image->width == 8);
    CHECK(img->image->rgb.size() == 8 * 4 * 3);
  }
  CHECK(json::parse(q.get(a.id)->report)["plan"].is_object());  // the server's report fields survive
  const auto counts = q.countByState();
  CHECK(counts.at(JobState::Done) == 4);
  CHECK(counts.at(JobState::Queued) == 0);
  CHECK(counts.at(JobState::Running) == 0);
  // Ended jobs leave no entries behind.
  CHECK(c.command({"HLEN", o.prefix + "entries"}).asInteger() == 0);
}

// The split rule: at most `ranges` ranges of a power-of-two spp, none under min_range_spp (unless the
// whole job is smaller).
// Without the floor a 32-spp job became 32 one-sample ranges, each paying a whole-film upload, merge
// and AOF write: a 256x256 job on one worker spent 5.6 s where rendering alone took 2.6 s.
TEST_CASE("redis queue: ranges of a job are at least min_range_spp, at most `ranges` of them", "[redis][queue]") {
  test::RedisServer server;
  RedisQueueOptions o;
  o.client = server.clientOptions();
  o.prefix = "split:";
  o.ranges_per_job = 32;
  o.min_range_spp = 4;
  RedisQueue q(o);
  redis::RedisClient c(o.client);
  auto split = [&](int spp) {
    const auto rec = q.submit(fakeScene(spp, 1), 0, "path", "{}");
    const redis::Reply r = c.command({"HMGET", o.prefix + "job:" + rec.id, "range_spp", "window"});
    return std::pair<long long, long long>(r[0].asInteger(), r[1].asInteger());
  };
  CHECK(split(32) == std::pair<long long, long long>(4, 8));      // the floor: 8 ranges of 4, not 32 of 1
  CHECK(split(1024) == std::pair<long long, long long>(32, 32));  // the cap: 32 ranges of 32
  CHECK(split(2) == std::pair<long long, long long>(2, 1));       // smaller than the floor: one range
  CHECK(split(130) == std::pair<long long, long long>(8, 17));    // ceil(130/32) = 5, up to a power of two
  CHECK(split(6) == std::pair<long long, long long>(4, 2));       // [0, 4) and [4, 6)
}

TEST_CASE("redis queue: bound, cancel of queued and running jobs", "[redis][queue]") {
  test::RedisServer server;
  auto o = options(server);
  o.max_queued = 2;
  RedisQueue q(o);
  redis::RedisClient c(o.client);
  RedisPassScheduler s(o);
  const auto j1 = q.submit(fakeScene(4, 1), 0, "path", "{}");
  const auto j2 = q.submit(fakeScene(4, 2), 0, "path", "{}");
  CHECK_THROWS_AS(q.submit(fakeScene(4, 3), 0, "path", "{}"), QueueFull);
  CHECK(q.list(10).size() == 2);  // the refused submission changed nothing

  auto r = q.cancel(j2.id);
  REQUIRE(r);
  CHECK(r->state == JobState::Cancelled);
  CHECK(q.queuedCount() == 1);
  CHECK_NOTHROW(q.submit(fakeScene(4, 3), 0, "path", "{}"));

  // Running: a worker holds a range when the cancel arrives; its commit is dropped.
  auto t = s.claim(c, "w", 0ms);
  REQUIRE(t);
  REQUIRE(t->job == j1.id);
  REQUIRE(s.start(c, *t) == JobState::Running);
  CHECK(s.watch(c, j1.id).stop == false);
  r = q.cancel(j1.id);
  CHECK(r->state == JobState::Cancelled);
  CHECK(s.watch(c, j1.id).stop);  // what a rendering worker polls between tiles
  CHECK(renderAndCommit(s, c, *t, q.get(j1.id)->scene) == CommitResult::Stale);
  CHECK(q.cancel(j1.id)->state == JobState::Cancelled);  // terminal: unchanged
  CHECK_FALSE(q.cancel("0123456789abcdef"));
  // None of the cancelled jobs' ranges is handed out any more.
  while (auto u = s.claim(c, "w", 0ms)) CHECK(u->job != j1.id);
}

TEST_CASE("worker_kill9_midjob: a dead worker's range is reclaimed, the image is bitwise the same",
          "[redis][queue]") {
  test::RedisServer server;
  const std::string scene = fakeScene(8, 7, 5);
  const std::string reference = referenceFilm(server, scene, "ref:");
  REQUIRE_FALSE(reference.empty());

  const auto o = options(server, "k:");
  RedisQueue q(o);
  redis::RedisClient c(o.client);
  RedisPassScheduler s(o);
  const auto job = q.submit(scene, 0, "path", "{}");
  // A worker claims a range and dies (kill -9: no commit, no heartbeat, no release).
  const auto dead = s.claim(c, "dead-worker", 0ms);
  REQUIRE(dead);
  REQUIRE(s.start(c, *dead) == JobState::Running);

  RedisPassWorker w1(o, workerOptions("w1")), w2(o, workerOptions("w2"));
  w1.start();
  w2.start();
  REQUIRE(waitFor([&] { return allTerminal(q, {job.id}); }, 20s));
  w1.stop();
  w2.stop();
  w1.join();
  w2.join();
  const auto rec = q.get(job.id);
  CHECK(rec->state == JobState::Done);
  CHECK(rec->attempts >= 2);  // the first start and the reclaim
  // At least the dead worker's range; more only if a loaded machine delayed a heartbeat (harmless).
  CHECK(w1.stats().reclaimed + w2.stats().reclaimed >= 1);
  CHECK(completionsOf(c, s, job.id) == 1);
  CHECK(filmOf(c, s, job.id) == reference);
}

TEST_CASE("slow_worker_fencing: (a) without heartbeat the peer's result wins, the stale one is refused",
          "[redis][queue]") {
  test::RedisServer server;
  const auto o = options(server);
  RedisQueue q(o);
  redis::RedisClient ca(o.client), cb(o.client);
  RedisPassScheduler sa(o), sb(o);
  const auto job = q.submit(fakeScene(2, 5), 0, "path", "{}");
  const auto ta = sa.claim(ca, "slow", 0ms);
  REQUIRE(ta);
  sa.start(ca, *ta);
  const auto other = sb.claim(cb, "peer", 0ms);  // the job's second range
  REQUIRE(other);
  CHECK_FALSE(sb.claim(cb, "peer", 0ms));  // the slow worker's range is not yet up for grabs
  std::this_thread::sleep_for(o.visibility_timeout + 100ms);
  const auto tb = sb.claim(cb, "peer", 0ms);
  REQUIRE(tb);
  CHECK(tb->entry == ta->entry);
  CHECK(tb->deliveries == 2);
  const std::string scene = q.get(job.id)->scene;
  CHECK(renderAndCommit(sb, cb, *tb, scene) == CommitResult::Committed);
  CHECK(renderAndCommit(sa, ca, *ta, scene) == CommitResult::Stale);  // woke up too late: fenced
  CHECK_FALSE(sa.heartbeat(ca, *ta));
  CHECK(renderAndCommit(sb, cb, *other, scene) == CommitResult::Committed);
  const auto m = sb.merge(cb, job.id);
  CHECK(m.finished);
  CHECK(m.merged_spp == 2);
  CHECK(ca.command({"SCARD", sa.jobKey(job.id) + ":done"}).asInteger() == 2);  // one result per range
  CHECK(completionsOf(ca, sa, job.id) == 1);
  CHECK_FALSE(sb.merge(cb, job.id).finished);  // never completed twice
}

TEST_CASE("slow_worker_fencing: (b) a heartbeating slow worker keeps its claim, delivered once",
          "[redis][queue]") {
  test::RedisServer server;
  auto o = options(server);
  o.visibility_timeout = 1000ms;  // heartbeats every 100 ms below: a loaded machine cannot fake a miss
  RedisQueue q(o);
  redis::RedisClient ca(o.client), cb(o.client);
  RedisPassScheduler sa(o), sb(o);
  const auto job = q.submit(fakeScene(2, 5), 0, "path", "{}");
  const auto ta = sa.claim(ca, "slow", 0ms);
  REQUIRE(ta);
  sa.start(ca, *ta);
  const auto other = sb.claim(cb, "peer", 0ms);
  REQUIRE(other);
  const std::string scene = q.get(job.id)->scene;
  CHECK(renderAndCommit(sb, cb, *other, scene) == CommitResult::Committed);
  const auto until = std::chrono::steady_clock::now() + 2500ms;  // 2.5 visibility timeouts
  while (std::chrono::steady_clock::now() < until) {
    CHECK(sa.heartbeat(ca, *ta));
    CHECK_FALSE(sb.claim(cb, "peer", 0ms));  // never reclaimed
    std::this_thread::sleep_for(100ms);
  }
  const auto p = ca.command({"XPENDING", sa.streamKey(ta->band), RedisPassScheduler::kGroup, ta->entry, ta->entry, "1"});
  REQUIRE(p.size() == 1);
  CHECK(p[0][1].asString() == "slow");
  CHECK(p[0][3].asInteger() == 1);  // delivery count untouched by the JUSTID heartbeats
  CHECK(renderAndCommit(sa, ca, *ta, scene) == CommitResult::Committed);
  CHECK(sa.merge(ca, job.id).finished);
}

TEST_CASE("poison_job_dead_letter: a job that kills its worker every time ends failed after N deliveries",
          "[redis][queue]") {
  test::RedisServer server;
  auto o = options(server);
  o.visibility_timeout = 200ms;
  RedisQueue q(o);
  redis::RedisClient c(o.client);
  RedisPassScheduler s(o);
  const auto poison = q.submit(fakeScene(1, 9), 0, "path", "{}");
  std::vector<int> deliveries;
  for (int i = 0; i < 10 && q.get(poison.id)->state != JobState::Failed; ++i) {
    // Each "worker" claims the range and crashes (never commits); the next one waits out the timeout.
    ClaimStats stats;
    if (auto t = s.claim(c, "crash-" + std::to_string(i), 0ms, &stats)) {
      s.start(c, *t);
      deliveries.push_back(t->deliveries);
    }
    std::this_thread::sleep_for(o.visibility_timeout + 50ms);
    if (i > 0 && deliveries.size() == std::size_t(o.max_deliveries)) s.claim(c, "next", 0ms, &stats);
  }
  CHECK(deliveries == std::vector<int>{1, 2, 3});  // never more than max_deliveries
  const auto rec = q.get(poison.id);
  CHECK(rec->state == JobState::Failed);
  CHECK(rec->error.find("delivered 3 times") != std::string::npos);
  const auto dead = c.command({"XRANGE", s.deadKey(), "-", "+"});
  REQUIRE(dead.size() == 1);
  CHECK(dead[0][1].asMap().at("job") == poison.id);
  CHECK(dead[0][1].asMap().at("deliveries") == "3");
}

TEST_CASE("poison_job_dead_letter: a job failing on every worker ends failed with its error, others flow",
          "[redis][queue]") {
  test::RedisServer server;
  auto o = options(server);
  o.visibility_timeout = 300ms;
  RedisQueue q(o);
  redis::RedisClient c(o.client);
  RedisPassScheduler s(o);
  const auto bad = q.submit(fakeScene(1, 1, 0, 0, "kernel exploded"), 0, "path", "{}");  // one range
  std::vector<std::string> good;
  for (int i = 0; i < 5; ++i) good.push_back(q.submit(fakeScene(4, 10 + i, 2), 0, "path", "{}").id);
  RedisPassWorker w1(o, workerOptions("w1")), w2(o, workerOptions("w2"));
  w1.start();
  w2.start();
  std::vector<std::string> all = good;
  all.push_back(bad.id);
  REQUIRE(waitFor([&] { return allTerminal(q, all); }, 30s));
  w1.stop();
  w2.stop();
  w1.join();
  w2.join();
  const auto rec = q.get(bad.id);
  CHECK(rec->state == JobState::Failed);
  CHECK(rec->error.find("kernel exploded") != std::string::npos);
  CHECK(w1.stats().poisoned + w2.stats().poisoned == 1);
  CHECK(w1.stats().errors + w2.stats().errors == std::uint64_t(o.max_deliveries));
  for (const auto& id : good) CHECK(q.get(id)->state == JobState::Done);
  CHECK(c.command({"XLEN", s.deadKey()}).asInteger() == 1);
}

TEST_CASE("stream_trim_pending: entries trimmed while pending are recovered from the index", "[redis][queue]") {
  test::RedisServer server;
  const std::string scene = fakeScene(4, 3);
  const std::string reference = referenceFilm(server, scene, "ref:");
  const auto o = options(server);
  RedisQueue q(o);
  redis::RedisClient c(o.client);
  RedisPassScheduler s(o);
  const auto job = q.submit(scene, 0, "path", "{}");
  const auto held = s.claim(c, "holder", 0ms);
  REQUIRE(held);
  s.start(c, *held);
  // An operator (or a bug) trims the stream to one entry: the pending entry and 3 unread ones vanish,
  // and the surviving entry has no job fields at all.
  c.command({"XADD", s.streamKey(held->band), "MAXLEN", "1", "*", "junk", "1"});
  CHECK(c.command({"XLEN", s.streamKey(held->band)}).asInteger() == 1);
  // The holder still commits its range (its PEL entry survived the trim).
  CHECK(renderAndCommit(s, c, *held, scene) == CommitResult::Committed);
  RedisPassWorker w(o, workerOptions("w"));
  w.start();
  REQUIRE(waitFor([&] { return allTerminal(q, {job.id}); }, 20s));
  w.stop();
  w.join();
  CHECK(q.get(job.id)->state == JobState::Done);
  CHECK(w.stats().reissued >= 3);
  CHECK(filmOf(c, s, job.id) == reference);
  CHECK(completionsOf(c, s, job.id) == 1);
}

TEST_CASE("redis_restart_recovery: SIGKILL of Redis with pending ranges, every job completes once",
          "[redis][queue]") {
  test::RedisServer server;
  auto o = options(server);
  o.visibility_timeout = 300ms;
  redis::RedisClient c(o.client);
  RedisPassScheduler s(o);
  std::vector<std::string> ids;
  {
    RedisQueue q(o);
    for (int i = 0; i < 6; ++i) ids.push_back(q.submit(fakeScene(4, 20 + i), i % 3 - 1, "path", "{}").id);
    for (int i = 0; i < 3; ++i) {
      auto t = s.claim(c, "doomed", 0ms);
      REQUIRE(t);
      s.start(c, *t);
    }
    const auto before = c.command({"XINFO", "GROUPS", s.streamKey("1")});
    server.kill9();
    // While Redis is down the API refuses work (503) instead of accepting what it cannot queue.
    CHECK_THROWS_AS(q.submit(fakeScene(4, 99), 0, "path", "{}"), QueueUnavailable);
    CHECK_THROWS_AS(q.get(ids[0]), QueueUnavailable);
    server.start();
    REQUIRE(waitFor([&] { return q.reachable(); }, 5s));
    CHECK(q.list(100).size() == 6);  // every accepted job is still there
    long long pending = 0;
    for (const auto& band : s.bandsHighFirst())
      pending += c.command({"XPENDING", s.streamKey(band), RedisPassScheduler::kGroup})[0].asInteger();
    CHECK(pending == 3);  // the PEL came back from the AOF
    (void)before;
  }
  RedisQueue q(o);
  RedisPassWorker w1(o, workerOptions("w1")), w2(o, workerOptions("w2"));
  w1.start();
  w2.start();
  REQUIRE(waitFor([&] { return allTerminal(q, ids); }, 30s));
  w1.stop();
  w2.stop();
  w1.join();
  w2.join();
  for (const auto& id : ids) {
    CHECK(q.get(id)->state == JobState::Done);
    CHECK(completionsOf(c, s, id) == 1);
  }
  CHECK(c.command({"GET", o.prefix + "completions"}).asInteger() == 6);
}

TEST_CASE("workers survive a Redis restart mid-job and finish it", "[redis][queue]") {
  test::RedisServer server;
  auto o = options(server);
  o.visibility_timeout = 500ms;
  o.ranges_per_job = 8;
  RedisQueue q(o);
  const auto job = q.submit(fakeScene(16, 4, 150), 0, "path", "{}");  // 8 ranges of 150 ms
  RedisPassWorker w1(o, workerOptions("w1")), w2(o, workerOptions("w2"));
  w1.start();
  w2.start();
  REQUIRE(waitFor([&] { return w1.stats().committed + w2.stats().committed >= 1; }, 10s));
  server.kill9();
  CHECK_THROWS_AS(q.get(job.id), QueueUnavailable);  // the API answers 503 meanwhile
  std::this_thread::sleep_for(300ms);
  server.start();
  REQUIRE(waitFor([&] { return allTerminal(q, {job.id}); }, 30s));
  w1.stop();
  w2.stop();
  w1.join();
  w2.join();
  CHECK(q.get(job.id)->state == JobState::Done);
  CHECK(json::parse(q.get(job.id)->report)["progress"]["spp"] == 16);
  CHECK(w1.stats().redis_errors + w2.stats().redis_errors >= 1);
}

TEST_CASE("merge exactness: 1 or 3 workers, ranges finishing in any order, give the same bits",
          "[redis][queue]") {
  test::RedisServer server;
  const std::string scene = fakeScene(24, 11, 2, 30);  // random durations: out-of-order completion
  const std::string one = referenceFilm(server, scene, "one:");
  const auto o = options(server, "three:");
  RedisQueue q(o);
  redis::RedisClient c(o.client);
  const auto job = q.submit(scene, 0, "path", "{}");
  std::vector<std::unique_ptr<RedisPassWorker>> ws;
  for (const char* name : {"w0", "w1", "w2"}) ws.push_back(std::make_unique<RedisPassWorker>(o, workerOptions(name)));
  for (auto& w : ws) w->start();
  REQUIRE(waitFor([&] { return allTerminal(q, {job.id}); }, 20s));
  for (auto& w : ws) w->stop();
  int busy = 0;
  for (auto& w : ws) {
    w->join();
    busy += w->stats().committed > 0;
  }
  CHECK(busy >= 2);  // the job really was split
  const std::string three = filmOf(c, q.scheduler(), job.id);
  CHECK(three == one);

  // The scheduler merges in range order; the same parts merged in that order outside Redis give the
  // same bits. (Whether another order would differ depends on the data: the 48-byte film folds its
  // octave statistics in fixed point, and this fake renderer's double sums happen to add exactly, so
  // the reversed order is not asserted to differ any more.)
  FakeRenderer r(parseFake(scene));
  std::vector<Film> parts(3);  // 24 spp in at most 4 ranges of a power of two: 3 ranges of 8
  for (int i = 0; i < 3; ++i) {
    Counters k;
    REQUIRE(r.render(std::uint64_t(8 * i), 8, StopToken(), parts[i], k));
  }
  Film forward(8, 4);
  for (int i = 0; i < 3; ++i) forward.merge(parts[i]);
  CHECK(forward.serialize() == one);
}

TEST_CASE("redis queue: events in order and the latest image, from any process", "[redis][queue]") {
  test::RedisServer server;
  const auto o = options(server);
  RedisQueue api(o), other_api(o);  // two API processes share one Redis
  const auto job = api.submit(fakeScene(8, 2, 10), 0, "path", "{}");
  std::mutex m;
  std::vector<JobEvent> events;
  auto sub = other_api.subscribe(job.id, [&](const JobEvent& e) {
    std::lock_guard lock(m);
    events.push_back(e);
  });
  RedisPassWorker w(o, workerOptions("w"));
  w.start();
  REQUIRE(waitFor([&] {
    std::lock_guard lock(m);
    return !events.empty() && events.back().type == "done";
  }, 20s));
  w.stop();
  w.join();
  sub.reset();
  std::lock_guard lock(m);
  int progress = 0, images = 0;
  std::uint64_t last_spp = 0;
  for (const auto& e : events) {
    CHECK(e.id == job.id);
    const json d = json::parse(e.data);
    if (e.type == "progress") {
      ++progress;
      CHECK(d["progress"]["spp"].get<std::uint64_t>() >= last_spp);  // publish order
      last_spp = d["progress"]["spp"];
    }
    if (e.type == "image") {
      ++images;
      CHECK(d["url"].get<std::string>().find("/v1/jobs/" + job.id + "/image") == 0);
    }
  }
  CHECK(progress == 4);
  CHECK(images == 4);
  CHECK(json::parse(events.back().data)["state"] == "done");
  const auto img = api.latestImage(job.id);
  REQUIRE(img);
  CHECK(img->spp == 8);
  CHECK(other_api.get(job.id)->state == JobState::Done);
}

TEST_CASE("redis queue: whole-job claims for a single-process worker pool", "[redis][queue]") {
  test::RedisServer server;
  auto o = options(server);
  o.visibility_timeout = 300ms;
  RedisQueue q(o);
  const auto j1 = q.submit(fakeScene(4, 1), 0, "path", "{}");
  const auto j2 = q.submit(fakeScene(4, 2), 1, "path", "{}");
  std::vector<std::string> cancelled;
  std::mutex m;
  q.onCancelRequested([&](const std::string& id) {
    std::lock_guard lock(m);
    cancelled.push_back(id);
  });
  auto c1 = q.claim("w0", 2s);
  REQUIRE(c1);
  CHECK(c1->id == j2.id);  // priority first
  CHECK(c1->state == JobState::Running);
  CHECK(c1->attempts == 1);
  auto img = std::make_shared<Image>();
  img->width = 2;
  img->height = 1;
  img->rgb = {0.1f, 0.2f, 0.3f, 0.4f, 0.5f, 0.6f};
  q.publishProgress(j2.id, R"({"progress":{"spp":2}})", R"([{"spp":2,"seconds":0.1,"error":0.5}])", img, 2);
  const auto live = q.latestImage(j2.id);
  REQUIRE(live);
  CHECK(live->spp == 2);
  CHECK(live->image->rgb == img->rgb);
  q.finish(j2.id, JobState::Done, "", R"({"progress":{"spp":4}})", "[]");
  CHECK(q.get(j2.id)->state == JobState::Done);

  auto c2 = q.claim("w0", 2s);
  REQUIRE(c2);
  CHECK(c2->id == j1.id);
  q.release(j1.id);  // graceful shutdown: back to queued, the claim not counted
  CHECK(q.get(j1.id)->state == JobState::Queued);
  CHECK(q.get(j1.id)->attempts == 0);
  auto c3 = q.claim("w1", 2s);
  REQUIRE(c3);
  CHECK(c3->attempts == 1);
  // w1 "dies": no progress for a visibility timeout, then another claim takes the job over.
  std::this_thread::sleep_for(o.visibility_timeout + 100ms);
  auto c4 = q.claim("w2", 2s);
  REQUIRE(c4);
  CHECK(c4->id == j1.id);
  CHECK(c4->attempts == 2);
  q.cancel(j1.id);  // held by a whole-job worker: cancel requested, the worker ends it
  CHECK(q.get(j1.id)->cancel_requested);
  REQUIRE(waitFor([&] {
    std::lock_guard lock(m);
    return !cancelled.empty();
  }, 5s));
  CHECK(cancelled.front() == j1.id);
  q.finish(j1.id, JobState::Cancelled, "cancelled by request", "{}", "[]");
  CHECK(q.get(j1.id)->state == JobState::Cancelled);
  q.shutdown();
  CHECK_FALSE(q.claim("w0", 1s));
}
