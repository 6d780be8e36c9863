// 200 concurrent submissions from a bounded client loop against a small queue bound: every accepted job
// reaches a terminal state, refusals are 503 with Retry-After, memory stays bounded.
#include <catch2/catch.hpp>
#include <nlohmann/json.hpp>

#include <atomic>
#include <mutex>
#include <thread>

#include "tests/server/ServerFixture.h"

using namespace lucent::test;
using nlohmann::json;
using namespace std::chrono_literals;

TEST_CASE("load 200 concurrent submissions and queue full 503", "[server][load]") {
  TempDir dir("load");
  Lucentd d(dir.path(), {"--max-queue", "40", "--publish-ms", "1000"});
  const long rssStart = d.rssKiB();
  const std::string body = scene(8, 8, 2, 0, 1);
  std::mutex m;
  std::vector<std::string> accepted;
  std::atomic<int> refused{0}, missingRetry{0}, other{0};
  std::atomic<int> next{0};
  std::string others;
  std::vector<std::thread> clients;
  for (int t = 0; t < 16; ++t)  // bounded: 16 connections share the 200 submissions
    clients.emplace_back([&] {
      while (next.fetch_add(1) < 200) {
        Reply r = post(d.port(), "/v1/jobs", body);
        if (r.status == 202) {
          std::lock_guard lock(m);
          accepted.push_back(json::parse(r.body)["id"]);
        } else if (r.status == 503) {
          ++refused;
          if (r.header("Retry-After").empty()) ++missingRetry;
        } else {
          ++other;
          std::lock_guard lock(m);
          others += std::to_string(r.status) + " " + r.body.substr(0, 120) + "; ";
        }
      }
    });
  for (auto& c : clients) c.join();
  INFO("accepted " << accepted.size() << ", refused " << refused << ", other answers: " << others);
  CHECK(accepted.size() + refused == 200);
  CHECK(other == 0);
  CHECK(refused > 0);  // 200 jobs cannot fit a 40-job queue behind one worker
  CHECK(missingRetry == 0);
  CHECK(accepted.size() >= 40);
  for (const auto& id : accepted) {
    std::string s = waitState(d.port(), id, [](const std::string& st) { return st == "done" || st == "failed" || st == "cancelled"; }, 60000ms);
    REQUIRE(s == "done");
  }
#if defined(LUCENT_SANITIZE)
  // ASan keeps freed memory in its quarantine (256 MiB by default) plus shadow memory: measured 717 MiB
  // growth here. The bound still catches memory that grows with the number of submissions.
  const long boundKiB = 1024 * 1024;
#else
  const long boundKiB = 200 * 1024;
#endif
  CHECK(d.rssKiB() < rssStart + boundKiB);
}
