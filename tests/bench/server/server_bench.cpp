// Prints: submission latency p50/p99 under 50 concurrent clients; submit -> first partial image for a
// 256x256 path job; wall time of a job through lucentd against `lucent render` of the same scene.
#include <algorithm>
#include <chrono>
#include <csignal>
#include <cstdio>
#include <cstdlib>
#include <fstream>
#include <mutex>
#include <nlohmann/json.hpp>
#include <thread>
#include <vector>

#include "tests/server/ServerFixture.h"

using namespace lucent::test;
using Clock = std::chrono::steady_clock;
using nlohmann::json;

static double ms(Clock::duration d) { return std::chrono::duration<double, std::milli>(d).count(); }

int main() {
  std::signal(SIGPIPE, SIG_IGN);
  TempDir dir("bench");
  {
    // 1. Submission latency: 50 clients x 20 submissions of a tiny job (the queue never fills).
    Lucentd d(dir.path() / "a", {"--max-queue", "100000", "--log-level", "warn", "--http-threads", "64"});
    const std::string body = scene(8, 8, 1, 0, 1);
    std::vector<double> lat;
    std::mutex m;
    std::vector<std::thread> clients;
    auto t0 = Clock::now();
    for (int c = 0; c < 50; ++c)
      clients.emplace_back([&] {
        for (int i = 0; i < 20; ++i) {
          auto s = Clock::now();
          Reply r = post(d.port(), "/v1/jobs", body);
          double v = ms(Clock::now() - s);
          std::lock_guard lock(m);
          lat.push_back(r.status == 202 ? v : 1e9);
        }
      });
    for (auto& t : clients) t.join();
    double total = ms(Clock::now() - t0);
    std::sort(lat.begin(), lat.end());
    std::printf("submission latency, 50 concurrent clients, %zu POSTs: p50 %.2f ms, p99 %.2f ms, max %.2f ms "
                "(%.0f submissions/s)\n",
                lat.size(), lat[lat.size() / 2], lat[lat.size() * 99 / 100], lat.back(), lat.size() / total * 1000);
  }
  const std::string big = scene(256, 256, 64, 0, 8);
  {
    // 2. Time to the first partial image.
    Lucentd d(dir.path() / "b", {"--log-level", "warn"});
    auto s = Clock::now();
    Reply r = post(d.port(), "/v1/jobs", big);
    std::string id = json::parse(r.body)["id"];
    double firstImage = -1, done = -1;
    readEvents(d.port(), id, std::chrono::seconds(120), [&](const SseEvent& e) {
      if (e.type == "image" && firstImage < 0) firstImage = ms(Clock::now() - s);
      if (e.type == "done") done = ms(Clock::now() - s);
      return true;
    });
    // Fetch the first image too: the time a client actually has pixels.
    std::printf("256x256 path job, 64 spp: submit -> first image event %.1f ms; submit -> done %.1f ms\n", firstImage,
                done);

    // 3. Overhead: same scene through lucentd (submit -> done event) vs `lucent render`.
    const auto scenePath = dir.path() / "big.json";
    std::ofstream(scenePath) << big;
    double cliBest = 1e18, srvBest = 1e18;
    for (int rep = 0; rep < 3; ++rep) {
      auto c0 = Clock::now();
      std::string cmd = std::string(LUCENT_CLI_PATH) + " render " + scenePath.string() + " -o " +
                        (dir.path() / "cli.png").string() + " --quiet";
      if (std::system(cmd.c_str()) != 0) std::printf("lucent render failed\n");
      cliBest = std::min(cliBest, ms(Clock::now() - c0));
      auto s0 = Clock::now();
      std::string jid = json::parse(post(d.port(), "/v1/jobs", big).body)["id"];
      readEvents(d.port(), jid, std::chrono::seconds(120));
      get(d.port(), "/v1/jobs/" + jid + "/image?format=png");
      srvBest = std::min(srvBest, ms(Clock::now() - s0));
    }
    std::printf("same scene, best of 3: lucent render %.1f ms (process start included), lucentd submit->done->PNG "
                "%.1f ms: overhead %+.1f %%\n",
                cliBest, srvBest, (srvBest / cliBest - 1) * 100);
  }
  return 0;
}
