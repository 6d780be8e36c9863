// Merge exactness with the real renderer: sample ranges rendered by different RenderSessions (other
// thread counts, other processes in production) and merged in range order give the bits of one
// session rendering the same ranges; and the Redis workers (1 or 2, real sessions) produce those bits.
#include <catch2/catch.hpp>
#include <nlohmann/json.hpp>

#include <algorithm>
#include <chrono>
#include <thread>

#include <nlohmann/json.hpp>

#include "renderer/denoise/Denoiser.h"
#include "renderer/render/Render.h"
#include "renderer/scene/SceneParser.h"
#include "server/jobs/redis/RedisPassWorker.h"
#include "server/jobs/redis/RedisQueue.h"
#include "tests/redis/RedisServerFixture.h"
#include "tests/redis/SmallScene.h"

using namespace lucent;
using namespace lucent::server;
using namespace std::chrono_literals;
using json = nlohmann::json;

namespace {

const std::string kScene = test::smallScene(24, 16, 8, 7);

std::shared_ptr<const SceneDesc> scene(int threads) {
  ParseOptions po;
  auto d = std::make_shared<SceneDesc>(parseScene(kScene, po));
  d->render.threads = threads;
  return d;
}

Film renderRange(RenderSession& s, std::uint64_t first, std::uint32_t count) {
  s.film().clear();
  Counters c;
  REQUIRE(s.renderSamples(first, count, StopToken(), c));
  return Film::deserialize(s.film().serialize());  // across a process boundary, as in production
}

// Runs `workers` Redis workers with real sessions (1 thread each) until job `id` ends (60 s at most).
void runWorkers(RedisQueue& q, const RedisQueueOptions& o, int workers, const std::string& id,
                std::chrono::milliseconds previewInterval = 1000ms) {
  std::vector<std::unique_ptr<RedisPassWorker>> ws;
  for (int i = 0; i < workers; ++i) {
    PassWorkerOptions w;
    w.factory = sessionRendererFactory(ParseOptions{}, 1);
    w.preview_interval = previewInterval;
    ws.push_back(std::make_unique<RedisPassWorker>(o, w));
  }
  for (auto& w : ws) w->start();
  const auto deadline = std::chrono::steady_clock::now() + 60s;
  while (!isTerminal(q.get(id)->state) && std::chrono::steady_clock::now() < deadline)
    std::this_thread::sleep_for(20ms);
  for (auto& w : ws) w->stop();
  for (auto& w : ws) w->join();
}

}  // namespace

TEST_CASE("merge exactness: ranges from different sessions merge to the single-session bits", "[redis][render]") {
  RenderSession one(scene(1));
  Film single(24, 16);
  for (std::uint64_t first = 0; first < 8; first += 2) single.merge(renderRange(one, first, 2));

  RenderSession a(scene(1)), b(scene(2));
  Film split(24, 16);
  std::vector<Film> parts;
  for (std::uint64_t first = 0; first < 8; first += 2) parts.push_back(renderRange(first % 4 ? b : a, first, 2));
  for (const Film& p : parts) split.merge(p);
  CHECK(split.serialize() == single.serialize());
  CHECK(single.pixel(12, 8).n == 8);
  CHECK(single.errorEstimate() > 0);  // a real, noisy render, not a constant image
}

TEST_CASE("redis workers with real sessions: 1 or 2 workers give the same bits", "[redis][render]") {
  test::RedisServer server;
  auto filmFor = [&](const std::string& prefix, int workers) {
    RedisQueueOptions o;
    o.client = server.clientOptions();
    o.prefix = prefix;
    o.ranges_per_job = 4;
    o.min_range_spp = 1;
    o.block = 50ms;
    RedisQueue q(o);
    const auto job = q.submit(kScene, 0, "path", "{}");
    runWorkers(q, o, workers, job.id);
    REQUIRE(q.get(job.id)->state == JobState::Done);
    redis::RedisClient c(o.client);
    return c.command({"GET", q.scheduler().jobKey(job.id) + ":film"}).asString();
  };
  const std::string one = filmFor("one:", 1);
  const std::string two = filmFor("two:", 2);
  CHECK(one == two);
  const Film f = Film::deserialize(one);
  CHECK(f.pixel(0, 0).n == 8);
}

// Adaptive sampling decides which pixels sample on from the film of every sample before a test point, so
// the farm runs an adaptive job as one range on one worker (RedisPassScheduler::submit): its film is the
// single session's, bit for bit, however the queue would have split the job; the status carries mean spp
// and the converged share; a job with a time budget is refused (there is no last sample to cut at).
// While the range renders, its worker publishes previews (every piece of 16 samples here): images and
// progress events before the end, convergence points, and the final film still the single session's.
TEST_CASE("redis farm: an adaptive job runs unsplit, the single session's bits, mean spp in the status",
          "[redis][render][adaptive]") {
  std::string text = test::smallScene(64, 48, 96, 7);
  const std::string at = R"("spp": 96,)";
  text.insert(text.find(at) + at.size(), R"( "adaptive": {"threshold": 0.05, "min_spp": 16},)");
  ParseOptions po;
  auto desc = std::make_shared<SceneDesc>(parseScene(text, po));
  desc->render.threads = 2;
  RenderSession single(desc);
  Counters counters;
  REQUIRE(single.renderSamples(0, 96, StopToken(), counters));
  const AdaptiveStats expected = adaptiveStats(single.film());
  REQUIRE(expected.converged > 0);  // the test exercises convergence: some pixels stopped...
  REQUIRE(expected.mean_spp < 96);  // ...so splitting into fresh-film ranges would differ

  test::RedisServer server;
  RedisQueueOptions o;
  o.client = server.clientOptions();
  o.ranges_per_job = 6;  // a plain 96-spp job would be 6 ranges of 16, each crossing a test point
  o.min_range_spp = 1;
  o.block = 50ms;
  RedisQueue q(o);
  const auto job = q.submit(text, 0, "path", "{}");
  runWorkers(q, o, 2, job.id, 1ms);
  const auto rec = q.get(job.id);
  REQUIRE(rec->state == JobState::Done);
  redis::RedisClient c(o.client);
  const std::string film = c.command({"GET", q.scheduler().jobKey(job.id) + ":film"}).asString();
  CHECK(film == single.film().serialize());
  const nlohmann::json report = nlohmann::json::parse(rec->report);
  CHECK(report["progress"]["mean_spp"].get<double>() == Approx(expected.mean_spp));
  CHECK(report["progress"]["converged"].get<double>() == Approx(expected.converged));
  const nlohmann::json conv = nlohmann::json::parse(rec->convergence);
  // One range, one merge, after the previews' points (16, 32, ... samples, the error falling).
  REQUIRE(conv.size() >= 2);
  CHECK(conv.back()["mean_spp"].get<double>() == Approx(expected.mean_spp));
  CHECK(conv[0]["spp"].get<int>() == 16);
  CHECK(conv[0]["error"].get<double>() > conv.back()["error"].get<double>());
  for (std::size_t i = 1; i < conv.size(); ++i) CHECK(conv[i]["spp"].get<int>() > conv[i - 1]["spp"].get<int>());
  // The events: images and progress before the end, in increasing spp.
  std::vector<int> images;
  for (const redis::Reply& e : c.command({"XRANGE", q.scheduler().jobKey(job.id) + ":ev", "-", "+"}).elements) {
    const auto f = e[1].asMap();
    if (f.at("type") == "image") images.push_back(nlohmann::json::parse(f.at("data"))["spp"].get<int>());
  }
  REQUIRE(images.size() >= 2);
  CHECK(images.front() == 16);
  CHECK(images.back() == 96);
  CHECK(std::is_sorted(images.begin(), images.end()));

  std::string timed = text;
  timed.insert(timed.find(at) + at.size(), R"( "seconds": 2,)");
  try {
    q.submit(timed, 0, "path", "{}");
    FAIL("an adaptive job with a time budget was accepted by the farm");
  } catch (const QueueRefused& e) {
    CHECK(e.pointer() == "/render/seconds");
  }
}

TEST_CASE("farm denoise: a range-split job is merged, then denoised once, as the merged film's NFOR", "[redis][render][denoise]") {
  test::RedisServer server;
  RedisQueueOptions o;
  o.client = server.clientOptions();
  o.prefix = "dn:";
  o.ranges_per_job = 4;
  o.min_range_spp = 1;
  o.block = 50ms;
  RedisQueue q(o);
  std::string sceneText = kScene;
  sceneText.replace(sceneText.find(R"("render": {)"), 11, R"("render": {"denoise": true, )");
  // The plan as JobService writes it into the initial report: the merge reads it to know it denoises.
  const auto job = q.submit(sceneText, 0, "path", R"({"plan": {"denoise": {"enabled": true}}})");
  runWorkers(q, o, 2, job.id);
  const auto rec = q.get(job.id);
  REQUIRE(rec->state == JobState::Done);
  redis::RedisClient c(o.client);
  const Film merged = Film::deserialize(c.command({"GET", q.scheduler().jobKey(job.id) + ":film"}).asString());
  REQUIRE(merged.keepsFeatures());  // every range film carried the features through the merge
  Image expected;
  const double expectedError = Denoiser(1).denoise(merged, expected);
  const auto denoised = q.latestDenoisedImage(job.id);
  REQUIRE(denoised);
  CHECK(denoised->spp == 8);
  CHECK(denoised->image->rgb == expected.rgb);
  CHECK(denoised->image->rgb != merged.resolve().rgb);
  const json report = json::parse(rec->report);
  REQUIRE(report["denoised_error_estimate"].is_number());
  CHECK(report["denoised_error_estimate"].get<double>() == Approx(expectedError));
  CHECK(report["denoise"]["final"] == true);
  const json conv = json::parse(rec->convergence);
  CHECK(conv.back()["denoiser"] == "final");
  // Denoised once at the end: one final denoised image event, at 8 spp.
  int finals = 0;
  const auto events = c.command({"XRANGE", q.scheduler().eventsKey(job.id), "-", "+"});
  for (const auto& e : events.asArray()) {
    const auto f = e[1].asMap();
    if (f.at("type") != "image") continue;
    const json d = json::parse(f.at("data"));
    finals += d.value("variant", "") == "denoised" && d["spp"] == 8;
  }
  CHECK(finals == 1);
}
