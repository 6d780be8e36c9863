// End to end through HTTP: submit -> image events -> done -> PNG/EXR; cancel; status fields; metrics;
// validate; priority; stream cap; CLI client.
#include <catch2/catch.hpp>
#include <nlohmann/json.hpp>

#include <cstdlib>
#include <fstream>
#include <iterator>
#include <map>
#include <thread>
#include <vector>

#include "tests/server/ServerFixture.h"

using namespace lucent::test;
using nlohmann::json;
using namespace std::chrono_literals;

namespace {
std::string submitOk(int port, const std::string& body, const std::string& query = "") {
  Reply r = post(port, "/v1/jobs" + query, body);
  INFO(r.body);
  REQUIRE(r.status == 202);
  json j = json::parse(r.body);
  REQUIRE(j["state"] == "queued");
  REQUIRE(r.header("Location") == "/v1/jobs/" + j["id"].get<std::string>());
  return j["id"];
}
}  // namespace

TEST_CASE("e2e submit streams partial images then done with PNG and EXR", "[server][e2e]") {
  TempDir dir("e2e");
  Lucentd d(dir.path(), {"--publish-ms", "100"});
  // A 2.5 s time budget with an unreachable spp: many passes, deterministic duration. (At 1.2 s a loaded
  // machine, load average 15, gave one image event before done: the passes the job made before the event
  // stream was read are not replayed one by one.)
  const std::string id = submitOk(d.port(), scene(48, 32, 1 << 20, 2.5));
  auto events = readEvents(d.port(), id, 30s);
  int images = 0;
  std::string last;
  for (const auto& e : events) {
    if (e.type == "image") {
      ++images;
      json j = json::parse(e.data);
      CHECK(j["spp"].get<int>() > 0);
      CHECK(j["url"].get<std::string>().rfind("/v1/jobs/" + id + "/image", 0) == 0);
    }
    last = e.type;
  }
  CHECK(images >= 2);
  REQUIRE(last == "done");

  Reply st = get(d.port(), "/v1/jobs/" + id);
  REQUIRE(st.status == 200);
  json s = json::parse(st.body);
  CHECK(s["id"] == id);
  CHECK(s["state"] == "done");
  CHECK(s["mode"] == "path");
  for (const char* k : {"spp", "target_spp", "seconds", "eta_seconds"}) CHECK(s["progress"].contains(k));
  CHECK(s["progress"]["spp"].get<int>() > 0);
  CHECK(s["error_estimate"].is_number());
  CHECK(s["plan"].contains("effects"));
  CHECK(s["counters"].contains("camera_rays"));

  Reply png = get(d.port(), "/v1/jobs/" + id + "/image?format=png");
  REQUIRE(png.status == 200);
  CHECK(png.header("Content-Type") == "image/png");
  CHECK(isPng(png.body, 48, 32));
  CHECK(png.header("X-Lucent-Spp") == std::to_string(s["progress"]["spp"].get<int>()));
  Reply exr = get(d.port(), "/v1/jobs/" + id + "/image?format=exr");
  REQUIRE(exr.status == 200);
  CHECK(isExr(exr.body));
  CHECK(get(d.port(), "/v1/jobs/" + id + "/image?format=gif").status == 400);

  Reply conv = get(d.port(), "/v1/jobs/" + id + "/convergence");
  REQUIRE(conv.status == 200);
  json c = json::parse(conv.body);
  REQUIRE(c.is_array());
  REQUIRE(c.size() >= 2);
  CHECK(c.back()["spp"].get<int>() > c.front()["spp"].get<int>());
  CHECK(c.back()["error"].get<double>() < c[1]["error"].get<double>());  // error falls as samples add up

  // A late subscriber gets the current state, the image and the final event at once.
  auto late = readEvents(d.port(), id, 5s);
  REQUIRE(late.size() >= 2);
  CHECK(late.front().type == "progress");
  CHECK(late.back().type == "done");

  json list = json::parse(get(d.port(), "/v1/jobs").body);
  REQUIRE(list.size() == 1);
  CHECK(list[0]["id"] == id);
  CHECK(json::parse(get(d.port(), "/healthz").body)["status"] == "ok");
}

TEST_CASE("partial images are box-filtered previews of at most --preview-pixels, the final image is full size",
          "[server][e2e]") {
  TempDir dir("preview");
  Lucentd d(dir.path(), {"--publish-ms", "100", "--preview-pixels", "1024"});
  // 64x48 = 3072 pixels > 1024: previewed in 2x2 blocks (32x24 = 768 pixels; 3x3 would be smaller still).
  const std::string id = submitOk(d.port(), scene(64, 48, 1 << 20, 2.0));
  int partials = 0;
  readEvents(d.port(), id, 30s, [&](const SseEvent& e) {
    if (e.type == "image" && partials == 0) {
      const Reply png = get(d.port(), "/v1/jobs/" + id + "/image?format=png");
      if (png.status == 200 && png.header("X-Lucent-Spp") != "" && stateOf(d.port(), id) == "running") {
        CHECK(isPng(png.body, 32, 24));
        ++partials;
      }
    }
    return true;
  });
  CHECK(partials == 1);
  REQUIRE(stateOf(d.port(), id) == "done");
  const Reply png = get(d.port(), "/v1/jobs/" + id + "/image?format=png");
  REQUIRE(png.status == 200);
  CHECK(isPng(png.body, 64, 48));
  // The finished job's thumbnail comes from its stored EXR (read strip by strip), at the asked size.
  const Reply thumb = get(d.port(), "/v1/jobs/" + id + "/thumbnail?size=32");
  REQUIRE(thumb.status == 200);
  CHECK(isPng(thumb.body, 32, 24));
  CHECK(thumb.header("X-Lucent-Spp") == png.header("X-Lucent-Spp"));
}

TEST_CASE("a finished job's PNG and EXR are streamed from the stored files: same bytes, Content-Length, headers",
          "[server][e2e][download]") {
  TempDir dir("download");
  const auto tokenFile = dir.path() / "token";
  std::ofstream(tokenFile) << "download-token-0123456789\n";
  Lucentd d(dir.path(), {"--token-file", tokenFile.string(), "--cors-origin", "http://allowed.example"});
  const std::map<std::string, std::string> auth = {{"Authorization", "Bearer download-token-0123456789"},
                                                   {"Origin", "http://allowed.example"}};
  // 1 spp of 512x384: noisy, so both files are several of the server's 64 KiB pieces.
  const Reply sub = post(d.port(), "/v1/jobs", scene(512, 384, 1), auth);
  REQUIRE(sub.status == 202);
  const std::string id = json::parse(sub.body)["id"];
  std::string state;
  const auto deadline = std::chrono::steady_clock::now() + 20s;
  do {
    std::this_thread::sleep_for(20ms);
    state = json::parse(get(d.port(), "/v1/jobs/" + id, auth).body)["state"];
  } while ((state == "queued" || state == "running") && std::chrono::steady_clock::now() < deadline);
  REQUIRE(state == "done");
  const std::string url = "/v1/jobs/" + id + "/image?format=";
  auto storedBytes = [&](const std::string& fmt) {
    std::ifstream in(dir.path() / "jobs" / id / ("image." + fmt), std::ios::binary);
    return std::string(std::istreambuf_iterator<char>(in), {});
  };
  for (const std::string fmt : {"png", "exr"}) {
    INFO(fmt);
    const std::string stored = storedBytes(fmt);
    REQUIRE(stored.size() > 2 * 64 * 1024);
    const Reply r = get(d.port(), url + fmt, auth);
    REQUIRE(r.status == 200);
    CHECK(r.body.size() == stored.size());
    CHECK(r.body == stored);
    CHECK(r.header("Content-Length") == std::to_string(stored.size()));
    CHECK(r.header("Transfer-Encoding").empty());
    CHECK(r.header("Content-Type") == (fmt == "png" ? "image/png" : "image/x-exr"));
    CHECK(r.header("Cache-Control") == "no-store");
    CHECK(r.header("X-Lucent-Spp") == "1");
    CHECK(r.header("Access-Control-Allow-Origin") == "http://allowed.example");
    // Without the token: the JSON envelope, no image bytes.
    const Reply no = get(d.port(), url + fmt);
    CHECK(no.status == 401);
    CHECK(json::parse(no.body)["error"]["code"] == "unauthorized");
  }
  // Concurrent downloads each get the whole file.
  const std::string exr = storedBytes("exr");
  std::vector<Reply> replies(4);
  std::vector<std::thread> clients;
  for (auto& r : replies) clients.emplace_back([&, rp = &r] { *rp = get(d.port(), url + "exr", auth); });
  for (auto& t : clients) t.join();
  for (const Reply& r : replies) {
    CHECK(r.status == 200);
    CHECK(r.body == exr);
  }
  // Errors keep their status and envelope.
  const Reply bad = get(d.port(), url + "gif", auth);
  CHECK(bad.status == 400);
  CHECK(json::parse(bad.body)["error"]["code"] == "bad_request");
  const Reply missing = get(d.port(), "/v1/jobs/0123456789abcdef/image?format=exr", auth);
  CHECK(missing.status == 404);
  CHECK(json::parse(missing.body)["error"]["code"] == "not_found");
}

TEST_CASE("cancel of a long job lands within a second", "[server][cancel]") {
  TempDir dir("cancel");
  Lucentd d(dir.path(), {"--publish-ms", "50"});
  const std::string id = submitOk(d.port(), scene(64, 64, 1 << 20));
  // Wait for a partial image so the cancel hits a job that is rendering.
  auto first = readEvents(d.port(), id, 20s, [](const SseEvent& e) { return e.type != "image"; });
  REQUIRE(!first.empty());
  REQUIRE(first.back().type == "image");
  auto t0 = std::chrono::steady_clock::now();
  Reply r = del(d.port(), "/v1/jobs/" + id);
  REQUIRE(r.status == 200);
  std::string s = waitState(d.port(), id, [](const std::string& st) { return st == "cancelled"; }, 3000ms);
  auto elapsed = std::chrono::steady_clock::now() - t0;
  CHECK(s == "cancelled");
  CHECK(elapsed < 1s);
  json st = json::parse(get(d.port(), "/v1/jobs/" + id).body);
  CHECK(st["error"].is_string());
  CHECK(isPng(get(d.port(), "/v1/jobs/" + id + "/image").body, 64, 64));
  CHECK(!json::parse(get(d.port(), "/v1/jobs/" + id + "/convergence").body).empty());
  // Cancelling a queued job is immediate; cancelling a finished one changes nothing.
  Reply again = del(d.port(), "/v1/jobs/" + id);
  CHECK(again.status == 200);
  CHECK(json::parse(again.body)["state"] == "cancelled");
  CHECK(del(d.port(), "/v1/jobs/0123456789abcdef").status == 404);
}

TEST_CASE("priority order and FIFO within a priority", "[server][queue]") {
  TempDir dir("prio");
  Lucentd d(dir.path());
  const std::string blocker = submitOk(d.port(), scene(32, 32, 1 << 20, 1.0));
  waitState(d.port(), blocker, [](const std::string& s) { return s == "running"; }, 5000ms);
  const std::string low1 = submitOk(d.port(), scene(8, 8, 4));
  const std::string low2 = submitOk(d.port(), scene(8, 8, 4));
  const std::string high = submitOk(d.port(), scene(8, 8, 4), "?priority=5");
  json withField = json::parse(scene(8, 8, 4));
  withField["priority"] = 3;
  const std::string mid = submitOk(d.port(), withField.dump());
  const std::string dropped = submitOk(d.port(), scene(8, 8, 4));
  Reply c = del(d.port(), "/v1/jobs/" + dropped);
  CHECK(json::parse(c.body)["state"] == "cancelled");
  for (const auto& id : {low1, low2, high, mid})
    REQUIRE(waitState(d.port(), id, [](const std::string& s) { return s == "done"; }, 20000ms) == "done");
  auto started = [&](const std::string& id) { return json::parse(get(d.port(), "/v1/jobs/" + id).body)["started_at"].get<double>(); };
  CHECK(started(high) < started(mid));
  CHECK(started(mid) < started(low1));
  CHECK(started(low1) < started(low2));
  CHECK(stateOf(d.port(), dropped) == "cancelled");
  CHECK(json::parse(get(d.port(), "/v1/jobs/" + high).body)["priority"] == 5);
}

TEST_CASE("metrics validate probe stream cap and web page", "[server][extensions]") {
  TempDir dir("ext");
  Lucentd d(dir.path(), {"--max-streams", "2"});
  Reply v = post(d.port(), "/v1/validate", scene(32, 32, 64));
  REQUIRE(v.status == 200);
  json p = json::parse(v.body);
  CHECK(p["triangles"] == 2);
  CHECK(p["one_spp_seconds"].get<double>() > 0);
  CHECK(p["eta_seconds"].get<double>() > 0);
  CHECK(p.contains("bvh_build_seconds"));
  CHECK(p.contains("bvh_memory_bytes"));
  CHECK(post(d.port(), "/v1/validate", "{\"film\": 1}").status == 422);
  // A target_error job's ETA comes from the probe's error estimate (two samples a pixel), not from spp:
  // 65 536 spp would take minutes, the target a fraction of that.
  json te = json::parse(scene(32, 32, 1 << 16));
  te["render"]["target_error"] = 0.05;
  Reply vt = post(d.port(), "/v1/validate", te.dump());
  REQUIRE(vt.status == 200);
  json pt = json::parse(vt.body);
  INFO(vt.body);
  REQUIRE(pt["one_spp_error"].is_number());
  const double e1 = pt["one_spp_error"].get<double>(), t1 = pt["one_spp_seconds"].get<double>();
  CHECK(e1 > 0.05);
  CHECK(pt["eta_seconds"].get<double>() == Approx(t1 * (e1 / 0.05) * (e1 / 0.05)).epsilon(1e-6));
  CHECK(pt["eta_seconds"].get<double>() < 0.1 * t1 * 65536);
  CHECK(json::parse(get(d.port(), "/v1/jobs").body).empty());  // validate never queues

  const std::string id = submitOk(d.port(), scene(16, 16, 16));
  waitState(d.port(), id, [](const std::string& s) { return s == "done"; }, 10000ms);
  Reply m = get(d.port(), "/metrics");
  REQUIRE(m.status == 200);
  CHECK(m.body.find("lucent_jobs{state=\"done\"} 1") != std::string::npos);
  CHECK(m.body.find("lucent_queue_length 0") != std::string::npos);
  CHECK(m.body.find("lucent_render_seconds_count 1") != std::string::npos);
  CHECK(m.body.find("lucent_samples_total") != std::string::npos);

  // Two long-lived streams fill the cap; the third is refused with 503 + Retry-After.
  const std::string longJob = submitOk(d.port(), scene(32, 32, 1 << 20, 3.0));
  std::atomic<int> opened{0};
  std::vector<std::thread> holders;
  for (int i = 0; i < 2; ++i)
    holders.emplace_back([&] { readEvents(d.port(), longJob, 2s, [&](const SseEvent&) { ++opened; return true; }); });
  while (opened < 2) std::this_thread::sleep_for(10ms);
  Reply third = get(d.port(), "/v1/jobs/" + longJob + "/events");
  CHECK(third.status == 503);
  CHECK(!third.header("Retry-After").empty());
  CHECK(get(d.port(), "/healthz").status == 200);
  for (auto& t : holders) t.join();
  del(d.port(), "/v1/jobs/" + longJob);

  Reply page = get(d.port(), "/");
  REQUIRE(page.status == 200);
  CHECK(page.header("Content-Type").rfind("text/html", 0) == 0);
  CHECK(page.body.find("EventSource") != std::string::npos);
}

TEST_CASE("lucent CLI submit watch status jobs cancel", "[server][cli]") {
  TempDir dir("cli");
  Lucentd d(dir.path());
  const auto scenePath = dir.path() / "scene.json";
  std::ofstream(scenePath) << scene(24, 24, 64);
  const auto out = dir.path() / "out.png";
  std::string cmd = std::string(LUCENT_CLI_PATH) + " submit " + scenePath.string() + " --server " + d.url() +
                    " --watch -o " + out.string() + " > " + (dir.path() / "id.txt").string() + " 2>/dev/null";
  REQUIRE(std::system(cmd.c_str()) == 0);
  std::ifstream outFile(out, std::ios::binary);
  std::string bytes((std::istreambuf_iterator<char>(outFile)), std::istreambuf_iterator<char>());
  CHECK(isPng(bytes, 24, 24));
  std::ofstream(dir.path() / "bad.json") << R"({"film": {"width": "wide"}})";
  std::string bad = std::string(LUCENT_CLI_PATH) + " submit " + (dir.path() / "bad.json").string() + " --server " +
                    d.url() + " 2> " + (dir.path() / "err.txt").string();
  int rc = std::system(bad.c_str());
  CHECK(WEXITSTATUS(rc) == 2);
  std::ifstream err(dir.path() / "err.txt");
  std::string line;
  std::getline(err, line);
  CHECK(line.rfind("error: /film/width: ", 0) == 0);
  std::string jobs = std::string(LUCENT_CLI_PATH) + " jobs --server " + d.url() + " > /dev/null";
  CHECK(std::system(jobs.c_str()) == 0);
  std::string missing = std::string(LUCENT_CLI_PATH) + " status 0123456789abcdef --server " + d.url() + " 2>/dev/null";
  CHECK(WEXITSTATUS(std::system(missing.c_str())) == 1);
}
