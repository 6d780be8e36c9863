// kill -9 loses no accepted job: queued jobs behind a long one all finish after a restart on the same
// --data, a finished image is byte-identical before and after, the long job resumes from its checkpoint.
#include <catch2/catch.hpp>
#include <nlohmann/json.hpp>

#include <thread>

#include "renderer/image/ImageIO.h"
#include "tests/server/ServerFixture.h"

using namespace lucent::test;
using nlohmann::json;
using namespace std::chrono_literals;

// The long job must still be running at the kill; under ASan (5-10x slower) a quarter of the samples
// keeps it running while the queued jobs behind it finish within the timeouts.
#if defined(LUCENT_SANITIZE)
constexpr int kLongSpp = 1024;
#else
constexpr int kLongSpp = 4096;
#endif

TEST_CASE("restart after kill -9 loses no accepted job", "[server][restart]") {
  TempDir dir("restart");
  std::string finished, longJob;
  std::vector<std::string> queued;
  std::string imageBefore;
  {
    Lucentd d(dir.path(), {"--checkpoint-ms", "200"});
    finished = json::parse(post(d.port(), "/v1/jobs", scene(24, 24, 32)).body)["id"];
    REQUIRE(waitState(d.port(), finished, [](const std::string& s) { return s == "done"; }, 10000ms) == "done");
    imageBefore = get(d.port(), "/v1/jobs/" + finished + "/image").body;
    REQUIRE(isPng(imageBefore, 24, 24));

    longJob = json::parse(post(d.port(), "/v1/jobs", scene(64, 64, kLongSpp, 0, 4)).body)["id"];
    for (int i = 0; i < 4; ++i) {
      Reply r = post(d.port(), "/v1/jobs", scene(16, 16, 16 + i));
      REQUIRE(r.status == 202);  // the 202 came after the commit: the row must survive the kill
      queued.push_back(json::parse(r.body)["id"]);
    }
    REQUIRE(waitState(d.port(), longJob, [](const std::string& s) { return s == "running"; }, 5000ms) == "running");
    // Let at least one checkpoint land (its file appears atomically).
    const auto cp = dir.path() / "jobs" / longJob / "checkpoint.bin";
    for (int i = 0; i < 500 && !std::filesystem::exists(cp); ++i) std::this_thread::sleep_for(20ms);
    REQUIRE(std::filesystem::exists(cp));
    REQUIRE(stateOf(d.port(), longJob) == "running");
    d.kill9();
  }
  Lucentd d(dir.path());
  for (const auto& id : queued)
    CHECK(waitState(d.port(), id, [](const std::string& s) { return s == "done"; }, 60000ms) == "done");
  CHECK(waitState(d.port(), longJob, [](const std::string& s) { return s == "done"; }, 60000ms) == "done");
  CHECK(d.log().find("job_resumed") != std::string::npos);  // from its checkpoint, not from zero
  json st = json::parse(get(d.port(), "/v1/jobs/" + longJob).body);
  CHECK(st["progress"]["spp"] == kLongSpp);
  CHECK(st["attempts"].get<int>() >= 2);
  CHECK(get(d.port(), "/v1/jobs/" + finished + "/image").body == imageBefore);
  CHECK(json::parse(get(d.port(), "/v1/jobs").body).size() == 6);
  // A graceful stop returns 0.
  CHECK(d.terminate() == 0);
}

TEST_CASE("SIGTERM mid-job: the job checkpoints at its pass, resumes after the restart, the same image",
          "[server][restart]") {
  TempDir dir("sigterm"), reference("sigterm-ref");
  // No periodic checkpoint within the test: the one on disk can only be the graceful stop's.
  // Long enough that the pass in flight at the SIGTERM is not the job's last (passes double up to ~1 s).
  const std::string job = scene(64, 64, kLongSpp / 2, 0, 4);
  std::string id;
  {
    Lucentd d(dir.path(), {"--checkpoint-ms", "3600000"});
    id = json::parse(post(d.port(), "/v1/jobs", job).body)["id"];
    // Some passes in, not finished.
    for (int i = 0; i < 1000; ++i) {
      const json st = json::parse(get(d.port(), "/v1/jobs/" + id).body);
      if (st["state"] == "running" && st["progress"]["spp"].get<int>() >= 4) break;
      std::this_thread::sleep_for(10ms);
    }
    REQUIRE(stateOf(d.port(), id) == "running");
    CHECK(d.terminate() == 0);
    const std::string log = d.log();
    CHECK(log.find("job_checkpointed") != std::string::npos);
    CHECK(std::filesystem::exists(dir.path() / "jobs" / id / "checkpoint.bin"));
  }
  Lucentd d(dir.path());
  REQUIRE(waitState(d.port(), id, [](const std::string& s) { return s == "done"; }, 60000ms) == "done");
  const std::string log = d.log();
  const auto resumed = log.find("\"job_resumed\"");
  REQUIRE(resumed != std::string::npos);
  CHECK(log.find("\"spp\":0", resumed) != log.find("\"spp\":", resumed));  // from its checkpoint, not 0
  const json st = json::parse(get(d.port(), "/v1/jobs/" + id).body);
  CHECK(st["progress"]["spp"] == kLongSpp / 2);
  CHECK(st["attempts"] == 1);  // a graceful stop is no attempt
  // The same samples in the same order: the image of an uninterrupted run, byte for byte.
  Lucentd r(reference.path());
  const std::string rid = json::parse(post(r.port(), "/v1/jobs", job).body)["id"];
  REQUIRE(waitState(r.port(), rid, [](const std::string& s) { return s == "done"; }, 60000ms) == "done");
  const lucent::Image a = lucent::decodeImage(get(d.port(), "/v1/jobs/" + id + "/image?format=exr").body);
  const lucent::Image b = lucent::decodeImage(get(r.port(), "/v1/jobs/" + rid + "/image?format=exr").body);
  REQUIRE(a.rgb.size() == b.rgb.size());
  double worst = 0;
  for (std::size_t i = 0; i < a.rgb.size(); ++i) worst = std::max(worst, double(std::abs(a.rgb[i] - b.rgb[i])));
  CHECK(worst == 0.0);
}
