// Abuse table: huge chunked body, header flood, slow-drip clients, deep JSON, header injection, tokens.
// Each is answered correctly while /healthz keeps answering in under a second and memory stays bounded.
#include <catch2/catch.hpp>
#include <nlohmann/json.hpp>
#include <sys/socket.h>
#include <unistd.h>

#include <atomic>
#include <fstream>
#include <thread>

#include "tests/server/ServerFixture.h"

using namespace lucent::test;
using nlohmann::json;
using namespace std::chrono_literals;

namespace {
// /healthz round trip in milliseconds (a fresh connection each time).
double healthMs(int port) {
  auto t0 = std::chrono::steady_clock::now();
  Reply r = get(port, "/healthz");
  double ms = std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - t0).count();
  return r.status == 200 ? ms : 1e9;
}

bool sendAll(int fd, const std::string& s) {
  std::size_t done = 0;
  while (done < s.size()) {
    ssize_t n = ::send(fd, s.data() + done, s.size() - done, MSG_NOSIGNAL);
    if (n <= 0) return false;
    done += static_cast<std::size_t>(n);
  }
  return true;
}

int statusOf(const std::string& raw) {
  if (raw.rfind("HTTP/1.1 ", 0) != 0) return 0;
  return std::stoi(raw.substr(9, 3));
}
}  // namespace

TEST_CASE("abuse chunked flood header flood deep JSON injection", "[server][abuse]") {
  TempDir dir("abuse");
  Lucentd d(dir.path(), {"--max-body", "1048576"});
  const long rss0 = d.rssKiB();

  SECTION("1 GiB chunked body is cut at the body cap") {
    int fd = connectLoopback(d.port());
    REQUIRE(fd >= 0);
    REQUIRE(sendAll(fd, "POST /v1/jobs HTTP/1.1\r\nHost: x\r\nTransfer-Encoding: chunked\r\n\r\n"));
    const std::string chunk = "100000\r\n" + std::string(0x100000, 'a') + "\r\n";  // 1 MiB chunks
    std::size_t sent = 0;
    while (sent < (1ull << 30) && sendAll(fd, chunk)) {
      sent += 0x100000;
      if (sent > (64u << 20)) break;  // the server must have stopped reading long before
    }
    std::string answer = readAll(fd, 3000ms);
    ::close(fd);
    INFO("sent " << sent << " bytes, answer " << answer.substr(0, 200));
    CHECK(sent <= (64u << 20));
    CHECK((answer.empty() || statusOf(answer) == 413));
    CHECK(d.rssKiB() < rss0 + 64 * 1024);
  }
  SECTION("10k headers") {
    int fd = connectLoopback(d.port());
    std::string req = "GET /v1/jobs HTTP/1.1\r\nHost: x\r\n";
    for (int i = 0; i < 10000; ++i) req += "X-H" + std::to_string(i) + ": v\r\n";
    req += "\r\n";
    sendAll(fd, req);
    std::string answer = readAll(fd, 3000ms);
    ::close(fd);
    int st = statusOf(answer);
    CHECK((st == 431 || st == 400 || answer.empty()));
    CHECK(healthMs(d.port()) < 1000);
  }
  SECTION("1 MiB header line") {
    int fd = connectLoopback(d.port());
    sendAll(fd, "GET /healthz HTTP/1.1\r\nHost: x\r\nX-Big: " + std::string(1 << 20, 'b') + "\r\n\r\n");
    std::string answer = readAll(fd, 3000ms);
    ::close(fd);
    CHECK(statusOf(answer) != 200);
  }
  SECTION("100k-deep JSON is refused before parsing") {
    Reply r = post(d.port(), "/v1/jobs", std::string(100000, '{') + std::string(100000, '}'));
    CHECK(r.status == 400);
    Reply a = post(d.port(), "/v1/jobs", "{\"a\":" + std::string(99990, '[') + std::string(99990, ']') + "}");
    CHECK(a.status == 400);
  }
  SECTION("header injection is never reflected") {
    int fd = connectLoopback(d.port());
    sendAll(fd, "GET /v1/jobs/x%0D%0ASet-Cookie:%20a=b HTTP/1.1\r\nHost: x\r\nOrigin: x%0D%0ASet-Cookie:a=b\r\n"
                "Connection: close\r\n\r\n");
    std::string answer = readAll(fd, 3000ms);
    ::close(fd);
    CHECK(statusOf(answer) == 404);
    CHECK(answer.find("Set-Cookie") == std::string::npos);
    CHECK(answer.find("Access-Control-Allow-Origin") == std::string::npos);
  }
  CHECK(healthMs(d.port()) < 1000);
  CHECK(json::parse(get(d.port(), "/v1/jobs").body).empty());
}

TEST_CASE("abuse 50 slow-drip connections", "[server][abuse][slowloris]") {
  TempDir dir("slow");
  Lucentd d(dir.path());
  std::atomic<bool> stop{false};
  std::vector<int> fds;
  for (int i = 0; i < 50; ++i) {
    int fd = connectLoopback(d.port());
    REQUIRE(fd >= 0);
    fds.push_back(fd);
  }
  std::thread dripper([&] {
    const std::string req = "POST /v1/jobs HTTP/1.1\r\nHost: x\r\nContent-Length: 100000\r\n\r\n";
    for (std::size_t i = 0; !stop; ++i) {
      for (int fd : fds) ::send(fd, &req[i % req.size()], 1, MSG_NOSIGNAL);
      std::this_thread::sleep_for(500ms);
    }
  });
  double worst = 0;
  for (int i = 0; i < 12; ++i) {
    worst = std::max(worst, healthMs(d.port()));
    std::this_thread::sleep_for(250ms);
  }
  stop = true;
  dripper.join();
  for (int fd : fds) ::close(fd);
  INFO("worst /healthz " << worst << " ms");
  CHECK(worst < 1000);
}

TEST_CASE("abuse bearer token and CORS allow list", "[server][abuse][auth]") {
  TempDir dir("auth");
  const auto tokenFile = dir.path() / "token";
  std::ofstream(tokenFile) << "s3cret-token-0123456789\n";
  Lucentd d(dir.path(), {"--token-file", tokenFile.string(), "--cors-origin", "http://allowed.example"});
  const std::string body = scene(8, 8, 2);
  CHECK(post(d.port(), "/v1/jobs", body).status == 401);
  CHECK(post(d.port(), "/v1/jobs", body, {{"Authorization", "Bearer wrong-token-0123456789"}}).status == 401);
  CHECK(post(d.port(), "/v1/jobs", body, {{"Authorization", "Bearer s3cret-token-012345678"}}).status == 401);
  Reply no = get(d.port(), "/v1/jobs");
  CHECK(no.status == 401);
  CHECK(json::parse(no.body)["error"]["code"] == "unauthorized");
  CHECK(get(d.port(), "/metrics").status == 401);
  CHECK(get(d.port(), "/healthz").status == 200);
  const std::map<std::string, std::string> ok = {{"Authorization", "Bearer s3cret-token-0123456789"}};
  CHECK(post(d.port(), "/v1/jobs", body, ok).status == 202);
  CHECK(get(d.port(), "/v1/jobs", ok).status == 200);

  auto allowed = ok;
  allowed["Origin"] = "http://allowed.example";
  CHECK(get(d.port(), "/v1/jobs", allowed).header("Access-Control-Allow-Origin") == "http://allowed.example");
  auto evil = ok;
  evil["Origin"] = "http://evil.example";
  CHECK(get(d.port(), "/v1/jobs", evil).header("Access-Control-Allow-Origin").empty());
  // Preflight: 204, methods only for the allowed origin.
  int fd = connectLoopback(d.port());
  sendAll(fd, "OPTIONS /v1/jobs HTTP/1.1\r\nHost: x\r\nOrigin: http://allowed.example\r\n"
              "Access-Control-Request-Method: POST\r\nConnection: close\r\n\r\n");
  std::string pre = readAll(fd, 2000ms);
  ::close(fd);
  CHECK(statusOf(pre) == 204);
  CHECK(pre.find("Access-Control-Allow-Methods") != std::string::npos);
}
