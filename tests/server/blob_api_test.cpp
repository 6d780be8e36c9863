// The blob REST contract of issue 26 through lucentd: PUT/GET/HEAD /v1/blobs/{sha256} and POST
// /v1/blobs/missing, row by row (400 bad_digest, 411, 413, 422 with nothing stored, 507 over the quota,
// 200 already stored, equal bytes back, the token), `Expect: 100-continue`, the metrics, and a kill -9
// in the middle of a 200 MB upload.
#include <catch2/catch.hpp>
#include <nlohmann/json.hpp>
#include <poll.h>
#include <sys/socket.h>
#include <unistd.h>

#include <filesystem>
#include <fstream>
#include <random>
#include <sstream>
#include <thread>

#include "tests/assets/BlobTestUtil.h"
#include "tests/server/ServerFixture.h"

using namespace lucent::test;
using nlohmann::json;
using namespace std::chrono_literals;
namespace fs = std::filesystem;

namespace {

std::string sha256(const std::string& s) { return sha256Hex(s); }

std::string bytes(std::size_t n, std::uint64_t seed) {
  std::mt19937_64 rng(seed);
  std::string s(n, '\0');
  for (auto& c : s) c = static_cast<char>(rng());
  return s;
}

// A deterministic stream of `total` bytes in 1 MiB pieces (a 200 MB body is never in memory whole).
void eachPiece(std::uint64_t total, std::uint64_t seed, const std::function<void(const char*, std::size_t)>& f) {
  std::mt19937_64 rng(seed);
  std::vector<std::uint64_t> piece(1 << 17);
  for (std::uint64_t sent = 0; sent < total;) {
    for (auto& v : piece) v = rng();
    const std::size_t n = std::size_t(std::min<std::uint64_t>(total - sent, piece.size() * 8));
    f(reinterpret_cast<const char*>(piece.data()), n);
    sent += n;
  }
}

bool sendAll(int fd, const char* p, std::size_t n) {
  while (n > 0) {
    const ssize_t k = ::send(fd, p, n, MSG_NOSIGNAL);
    if (k <= 0) return false;
    p += k;
    n -= std::size_t(k);
  }
  return true;
}

// One whole response (header and Content-Length body), without waiting for the server's close.
std::string readResponse(int fd, std::chrono::milliseconds timeout) {
  std::string out;
  const auto deadline = std::chrono::steady_clock::now() + timeout;
  char buf[4096];
  while (std::chrono::steady_clock::now() < deadline) {
    const auto end = out.find("\r\n\r\n");
    if (end != std::string::npos) {
      const auto cl = out.find("Content-Length: ");
      const std::size_t length = cl == std::string::npos || cl > end ? 0 : std::stoul(out.substr(cl + 16));
      if (out.size() >= end + 4 + length) return out;
    }
    pollfd p{fd, POLLIN, 0};
    if (::poll(&p, 1, 50) <= 0) continue;
    const ssize_t n = ::recv(fd, buf, sizeof buf, 0);
    if (n <= 0) break;
    out.append(buf, std::size_t(n));
  }
  return out;
}

int statusOf(const std::string& raw) {
  return raw.rfind("HTTP/1.1 ", 0) == 0 ? std::atoi(raw.c_str() + 9) : 0;
}

std::string code(const Reply& r) {
  const json j = json::parse(r.body, nullptr, false);
  return j.is_object() && j.contains("error") ? j["error"].value("code", "") : "";
}

double metric(int port, const std::string& name) {
  const std::string text = get(port, "/metrics").body;
  const auto at = text.find("\n" + name + " ");
  return at == std::string::npos ? -1 : std::atof(text.c_str() + at + name.size() + 2);
}

}  // namespace

TEST_CASE("blobs: the REST contract, row by row", "[server][blobs]") {
  TempDir dir("blobs");
  Lucentd d(dir.path(), {"--max-blob-bytes", "1MiB", "--max-store-bytes", "3MiB"});
  const int port = d.port();
  const std::string a = bytes(800 << 10, 1);
  const std::string da = sha256(a);

  // 400 bad_digest: not 64 lower-case hex digits (path and list alike).
  for (const std::string& bad : {std::string("abc"), std::string(64, 'A'), std::string(63, 'a') + "g", std::string(65, 'a')}) {
    INFO(bad);
    const Reply r = put(port, "/v1/blobs/" + bad, a);
    CHECK(r.status == 400);
    CHECK(code(r) == "bad_digest");
    CHECK(get(port, "/v1/blobs/" + bad).status == 400);
  }
  // 422 digest_mismatch, nothing stored.
  const std::string other = sha256("other bytes");
  Reply r = put(port, "/v1/blobs/" + other, a);
  CHECK(r.status == 422);
  CHECK(code(r) == "digest_mismatch");
  CHECK(head(port, "/v1/blobs/" + other).status == 404);
  CHECK(head(port, "/v1/blobs/" + da).status == 404);
  CHECK(metric(port, "lucent_blobs_stored") == 0);
  CHECK(filesUnder(dir.path() / "blobs") == 0);
  // 413 too_large over --max-blob-bytes, answered from the header.
  r = put(port, "/v1/blobs/" + sha256(bytes((1 << 20) + 1, 2)), bytes((1 << 20) + 1, 2));
  CHECK(r.status == 413);
  CHECK(code(r) == "too_large");
  // 411: no Content-Length (a chunked body).
  {
    const int fd = connectLoopback(port);
    REQUIRE(fd >= 0);
    const std::string req = "PUT /v1/blobs/" + da + " HTTP/1.1\r\nHost: x\r\nTransfer-Encoding: chunked\r\n\r\n5\r\nhello\r\n0\r\n\r\n";
    REQUIRE(sendAll(fd, req.data(), req.size()));
    const std::string raw = readResponse(fd, 5s);
    ::close(fd);
    CHECK(statusOf(raw) == 411);
    CHECK(raw.find("length_required") != std::string::npos);
  }
  // 201, then 200 for the same bytes (read and dropped).
  r = put(port, "/v1/blobs/" + da, a);
  REQUIRE(r.status == 201);
  json j = json::parse(r.body);
  CHECK(j["sha256"] == da);
  CHECK(j["size"] == a.size());
  CHECK(j["stored"] == true);
  CHECK(r.header("Location") == "/v1/blobs/" + da);
  r = put(port, "/v1/blobs/" + da, a);
  CHECK(r.status == 200);
  CHECK(json::parse(r.body)["stored"] == false);
  // Equal bytes back; HEAD has the size and no body.
  r = get(port, "/v1/blobs/" + da);
  REQUIRE(r.status == 200);
  CHECK(r.body == a);
  CHECK(r.header("Content-Type") == "application/octet-stream");
  CHECK(r.header("ETag") == "\"" + da + "\"");
  r = head(port, "/v1/blobs/" + da);
  CHECK(r.status == 200);
  CHECK(r.header("Content-Length") == std::to_string(a.size()));
  CHECK(r.body.empty());
  // The empty blob is a blob.
  const std::string empty = sha256("");
  CHECK(put(port, "/v1/blobs/" + empty, "").status == 201);
  CHECK(get(port, "/v1/blobs/" + empty).status == 200);
  // The missing list: absent ones once, in order; bad entries at their pointer; at most 10 000.
  const std::string x = sha256("x"), y = sha256("y");
  r = post(port, "/v1/blobs/missing", json{{"blobs", {x, da, y, x}}}.dump());
  REQUIRE(r.status == 200);
  CHECK(json::parse(r.body)["missing"] == json::array({x, y}));
  r = post(port, "/v1/blobs/missing", json{{"blobs", {da, "sha256:" + da}}}.dump());
  CHECK(r.status == 400);
  CHECK(code(r) == "bad_digest");
  CHECK(json::parse(r.body)["error"]["pointer"] == "/blobs/1");
  CHECK(post(port, "/v1/blobs/missing", R"({"blob": []})").status == 400);
  CHECK(post(port, "/v1/blobs/missing", "{").status == 400);
  CHECK(post(port, "/v1/blobs/missing", json{{"blobs", std::vector<std::string>(10001, da)}}.dump()).status == 413);
  CHECK(post(port, "/v1/blobs/missing", json{{"blobs", std::vector<std::string>(10000, da)}}.dump()).status == 200);
  // GET of /v1/blobs/missing is not a digest "missing": the concrete path has POST only.
  CHECK(get(port, "/v1/blobs/missing").status == 405);

  // 507 insufficient_storage past --max-store-bytes (3 MiB): 0.8 + 0.9 + 0.9 fit, another 0.9 does not.
  const std::string b = bytes(900 << 10, 3), c = bytes(900 << 10, 4), e = bytes(900 << 10, 5);
  CHECK(put(port, "/v1/blobs/" + sha256(b), b).status == 201);
  CHECK(put(port, "/v1/blobs/" + sha256(c), c).status == 201);
  r = put(port, "/v1/blobs/" + sha256(e), e);
  CHECK(r.status == 507);
  CHECK(code(r) == "insufficient_storage");
  CHECK(head(port, "/v1/blobs/" + sha256(e)).status == 404);
  CHECK(put(port, "/v1/blobs/" + da, a).status == 200);  // a stored blob is still answered
  CHECK(filesUnder(dir.path() / "blobs" / "tmp") == 0);

  // The metrics.
  CHECK(metric(port, "lucent_blobs_stored") == 4);
  CHECK(metric(port, "lucent_blob_store_bytes") == double(a.size() + b.size() + c.size()));
  // Received: a twice (the 200s read it), the empty one, b, c, a once more; not the refused bodies.
  CHECK(metric(port, "lucent_blob_bytes_received_total") == double(4 * a.size() + b.size() + c.size()));
  CHECK(get(port, "/metrics").body.find("lucent_blob_uploads_total{outcome=\"over_quota\"} 1") != std::string::npos);
}

TEST_CASE("blobs: the bearer token guards every blob route - Expect: 100-continue is answered after the checks",
          "[server][blobs]") {
  TempDir dir("blobtoken");
  const std::string token = "0123456789abcdef0123";
  std::ofstream(dir.path() / "token") << token;
  Lucentd d(dir.path(), {"--token-file", (dir.path() / "token").string(), "--max-store-bytes", "1MiB"});
  const int port = d.port();
  const std::string a = bytes(5000, 7), da = sha256(a);
  const std::map<std::string, std::string> auth = {{"Authorization", "Bearer " + token}};
  CHECK(put(port, "/v1/blobs/" + da, a).status == 401);
  CHECK(put(port, "/v1/blobs/" + da, a, {{"Authorization", "Bearer wrong-token-0000000"}}).status == 401);
  CHECK(head(port, "/v1/blobs/" + da, auth).status == 404);
  CHECK(put(port, "/v1/blobs/" + da, a, auth).status == 201);
  CHECK(get(port, "/v1/blobs/" + da).status == 401);
  CHECK(head(port, "/v1/blobs/" + da).status == 401);
  CHECK(post(port, "/v1/blobs/missing", json{{"blobs", {da}}}.dump()).status == 401);
  CHECK(get(port, "/v1/blobs/" + da, auth).body == a);
  CHECK(get(port, "/v1/blobs/" + da + "?access_token=" + token).body == a);

  // With Expect: 100-continue a refused upload is answered before a byte of its body is sent...
  auto expect = [&](const std::string& digest, std::size_t length, bool withToken) {
    const int fd = connectLoopback(port);
    const std::string req = "PUT /v1/blobs/" + digest + " HTTP/1.1\r\nHost: x\r\nContent-Length: " +
                            std::to_string(length) + "\r\nExpect: 100-continue\r\n" +
                            (withToken ? "Authorization: Bearer " + token + "\r\n" : "") + "\r\n";
    sendAll(fd, req.data(), req.size());
    std::string raw = readResponse(fd, 3s);
    return std::make_pair(fd, raw);
  };
  for (const auto& [digest, length, withToken, status] :
       {std::tuple{da, a.size(), false, 401}, std::tuple{std::string("nope"), a.size(), true, 400},
        std::tuple{sha256("big"), std::size_t(2 << 20), true, 507}, std::tuple{da, a.size() + 1, true, 422}}) {
    auto [fd, raw] = expect(digest, length, withToken);
    ::close(fd);
    INFO(raw);
    CHECK(statusOf(raw) == status);
    CHECK(raw.find("Connection: close") != std::string::npos);
  }
  // ... and an accepted one gets "100 Continue", then its answer once the body is in.
  const std::string b = bytes(3000, 8), db = sha256(b);
  const int fd = connectLoopback(port);
  const std::string req = "PUT /v1/blobs/" + db + " HTTP/1.1\r\nHost: x\r\nContent-Length: " + std::to_string(b.size()) +
                          "\r\nExpect: 100-continue\r\nAuthorization: Bearer " + token + "\r\n\r\n";
  sendAll(fd, req.data(), req.size());
  const std::string cont = readAll(fd, 500ms);
  CHECK(statusOf(cont) == 100);
  sendAll(fd, b.data(), b.size());
  const std::string raw = readResponse(fd, 5s);
  ::close(fd);
  CHECK(statusOf(raw) == 201);
  CHECK(get(port, "/v1/blobs/" + db, auth).body == b);
}

TEST_CASE("blobs: kill -9 in the middle of a 200 MB upload leaves nothing - after the restart it uploads",
          "[server][blobs][slow]") {
  TempDir dir("blobkill");
  const std::uint64_t total = 200'000'000;
  Sha256 h;
  eachPiece(total, 42, [&](const char* p, std::size_t n) { h.update(p, n); });
  const std::string digest = h.hex();
  const std::string request = "PUT /v1/blobs/" + digest + " HTTP/1.1\r\nHost: x\r\nContent-Length: " +
                              std::to_string(total) + "\r\n\r\n";
  auto upload = [&](int port, std::uint64_t upTo) {
    const int fd = connectLoopback(port);
    REQUIRE(fd >= 0);
    REQUIRE(sendAll(fd, request.data(), request.size()));
    std::uint64_t sent = 0;
    eachPiece(total, 42, [&](const char* p, std::size_t n) {
      if (sent >= upTo) return;
      const std::size_t k = std::size_t(std::min<std::uint64_t>(n, upTo - sent));
      if (sendAll(fd, p, k)) sent += k;
    });
    return fd;
  };
  {
    Lucentd d(dir.path());
    const int fd = upload(d.port(), total / 2);
    // The first half is on its way to disk: a temporary file, no blob.
    const auto deadline = std::chrono::steady_clock::now() + 20s;
    while (filesUnder(dir.path() / "blobs" / "tmp") == 0 && std::chrono::steady_clock::now() < deadline)
      std::this_thread::sleep_for(20ms);
    CHECK(filesUnder(dir.path() / "blobs" / "tmp") == 1);
    d.kill9();
    ::close(fd);
    CHECK(filesUnder(dir.path() / "blobs" / "sha256") == 0);
  }
  Lucentd d(dir.path());
  CHECK(filesUnder(dir.path() / "blobs" / "tmp") == 0);
  CHECK(head(d.port(), "/v1/blobs/" + digest).status == 404);
  CHECK(metric(d.port(), "lucent_blobs_stored") == 0);
  const int fd = upload(d.port(), total);
  const std::string raw = readResponse(fd, 60s);
  ::close(fd);
  INFO(raw);
  REQUIRE(statusOf(raw) == 201);
  // (The 201 says the server hashed the bytes to the digest; the store tests compare bytes.)
  CHECK(head(d.port(), "/v1/blobs/" + digest).header("Content-Length") == std::to_string(total));
  CHECK(filesUnder(dir.path() / "blobs" / "tmp") == 0);
}

namespace {

std::string fileBytes(const fs::path& p) {
  std::ifstream in(p, std::ios::binary);
  std::stringstream ss;
  ss << in.rdbuf();
  return ss.str();
}

// A GLB of a glTF JSON text whose buffers are data: URIs (no BIN chunk).
std::string glbOf(std::string json) {
  while (json.size() % 4) json += ' ';
  auto le = [](std::uint32_t v) {
    std::string s(4, '\0');
    for (int i = 0; i < 4; ++i) s[std::size_t(i)] = static_cast<char>(v >> (8 * i));
    return s;
  };
  return "glTF" + le(2) + le(std::uint32_t(12 + 8 + json.size())) + le(std::uint32_t(json.size())) + "JSON" + json;
}

Reply postGlb(int port, const std::string& query, const std::string& glb) {
  return post(port, "/v1/jobs" + query, glb, {{"Content-Type", "model/gltf-binary"}});
}

const fs::path kData = fs::path(LUCENT_SOURCE_DIR) / "tests" / "data";

}  // namespace

TEST_CASE("blobs: a GLB alone is a job (its camera or a framing one, its lights or sky and sun) - a manifest scene "
          "is 424 until its blobs are stored",
          "[server][blobs][glb]") {
  TempDir dir("glb");
  Lucentd d(dir.path(), {"--max-blob-bytes", "1MiB"});
  const int port = d.port();

  // No camera, no lights: a framing camera, an environment and a sun.
  const std::string quad = fileBytes(kData / "blender" / "textured_quad.glb");
  Reply r = postGlb(port, "?width=48&height=32&spp=8", quad);
  INFO(r.body);
  REQUIRE(r.status == 202);
  const std::string id = json::parse(r.body)["id"];
  CHECK(waitState(port, id, [](const std::string& s) { return s == "done" || s == "failed"; }, 60s) == "done");
  json scene = json::parse(get(port, "/v1/jobs/" + id + "/scene").body);
  CHECK(scene["assets"] == json{{"model.glb", "sha256:" + sha256(quad)}});
  CHECK(scene["shapes"] == json::array({{{"type", "gltf"}, {"file", "model.glb"}, {"material", "gltf_default"}}}));
  CHECK(scene["materials"]["gltf_default"]["metallic"] == 1);  // glTF's default material
  CHECK(scene["film"] == json{{"width", 48}, {"height", 32}});
  CHECK(scene["render"]["spp"] == 8);
  CHECK(scene["camera"]["type"] == "perspective");
  REQUIRE(scene["lights"].size() == 2);
  CHECK(scene["lights"][0]["type"] == "environment");
  CHECK(scene["lights"][1]["type"] == "directional");
  CHECK(head(port, "/v1/blobs/" + sha256(quad)).status == 200);  // the GLB is a blob like any other
  const Reply png = get(port, "/v1/jobs/" + id + "/image?format=png");
  CHECK(isPng(png.body, 48, 32));

  // Its own camera and lights (Blender's export, as a GLB): the file's camera, no lights added.
  const std::string cam = glbOf(fileBytes(kData / "blender" / "lights_camera.gltf"));
  r = postGlb(port, "?width=40&height=30&spp=4&mode=path", cam);
  REQUIRE(r.status == 202);
  const std::string id2 = json::parse(r.body)["id"];
  CHECK(waitState(port, id2, [](const std::string& s) { return s == "done" || s == "failed"; }, 60s) == "done");
  scene = json::parse(get(port, "/v1/jobs/" + id2 + "/scene").body);
  CHECK(scene["camera"] == json{{"type", "gltf"}, {"shape", 0}, {"camera", 0}});
  CHECK(scene["lights"] == json::array());
  CHECK(scene["render"]["mode"] == "path");

  // Bad input: 4xx with a pointer, never a 5xx; a bad query costs no upload.
  const double received = metric(port, "lucent_blob_bytes_received_total");
  for (const auto& [query, pointer] : {std::pair{"?width=0", "/width"}, std::pair{"?spp=x", "/spp"},
                                       std::pair{"?seconds=-1", "/seconds"}, std::pair{"?mode=cartoon", "/mode"},
                                       std::pair{"?colour=red", "/colour"}}) {
    r = postGlb(port, query, quad);
    INFO(query << " " << r.body);
    CHECK(r.status == 400);
    CHECK(json::parse(r.body)["error"]["pointer"] == pointer);
  }
  CHECK(metric(port, "lucent_blob_bytes_received_total") == received);
  r = postGlb(port, "", "not a glb at all");
  CHECK(r.status == 422);
  CHECK(json::parse(r.body)["error"]["pointer"] == "");
  r = postGlb(port, "", quad.substr(0, quad.size() / 2));  // truncated
  CHECK(r.status == 422);
  std::string broken = quad;
  broken.replace(broken.find("\"accessors\""), 11, "\"accessorz\"");  // the JSON chunk no longer glTF
  r = postGlb(port, "", broken);
  INFO(r.body);
  CHECK(r.status / 100 == 4);
  r = postGlb(port, "", bytes(2 << 20, 9));
  CHECK(r.status == 413);

  // A scene with its files in its manifest: 424 naming the one whose blob is not stored, then done once
  // it is uploaded (the server's --assets holds none of them).
  json manifest = json::object();
  std::map<std::string, std::string> files;
  for (const char* name : {"quad.gltf", "quad.bin", "quad_basecolor.png"}) {
    files[name] = fileBytes(kData / "gltf" / name);
    manifest[name] = "sha256:" + sha256(files[name]);
    if (std::string(name) != "quad.bin") REQUIRE(put(port, "/v1/blobs/" + sha256(files[name]), files[name]).status == 201);
  }
  const json withAssets = {{"assets", manifest},
                           {"film", {{"width", 24}, {"height", 16}}},
                           {"camera", {{"position", {0, 0, 2.5}}, {"look_at", {0, 0, 0}}}},
                           {"render", {{"spp", 4}}},
                           {"shapes", {{{"type", "gltf"}, {"file", "quad.gltf"}}}},
                           {"lights", {{{"type", "environment"}, {"radiance", {1, 1, 1}}}}}};
  r = post(port, "/v1/jobs", withAssets.dump());
  CHECK(r.status == 424);
  CHECK(code(r) == "missing_assets");
  CHECK(json::parse(r.body)["error"]["missing"] == json::array({"quad.bin"}));
  CHECK(json::parse(post(port, "/v1/blobs/missing", json{{"blobs", {sha256(files["quad.bin"])}}}.dump()).body)["missing"]
            .size() == 1);
  REQUIRE(put(port, "/v1/blobs/" + sha256(files["quad.bin"]), files["quad.bin"]).status == 201);
  r = post(port, "/v1/jobs", withAssets.dump());
  REQUIRE(r.status == 202);
  CHECK(waitState(port, json::parse(r.body)["id"], [](const std::string& st) { return st == "done" || st == "failed"; },
                  60s) == "done");
}

TEST_CASE("blobs: the sweep removes an old unreferenced blob and keeps a queued job's", "[server][blobs][gc]") {
  TempDir dir("blobgc");
  Lucentd d(dir.path(), {"--blob-grace", "1s", "--workers", "0"});  // no workers: the job stays queued
  const int port = d.port();
  const std::string orphan = bytes(1000, 20);
  const std::string quad = fileBytes(kData / "blender" / "textured_quad.glb");  // self-contained
  REQUIRE(put(port, "/v1/blobs/" + sha256(orphan), orphan).status == 201);
  REQUIRE(put(port, "/v1/blobs/" + sha256(quad), quad).status == 201);
  const json s = {{"assets", {{"quad.glb", "sha256:" + sha256(quad)}}},
                  {"film", {{"width", 8}, {"height", 8}}},
                  {"shapes", {{{"type", "gltf"}, {"file", "quad.glb"}}}},
                  {"lights", {{{"type", "environment"}, {"radiance", {1, 1, 1}}}}}};
  const Reply r = post(port, "/v1/jobs", s.dump());
  INFO(r.body);
  REQUIRE(r.status == 202);
  const auto deadline = std::chrono::steady_clock::now() + 15s;
  while (head(port, "/v1/blobs/" + sha256(orphan)).status == 200 && std::chrono::steady_clock::now() < deadline)
    std::this_thread::sleep_for(100ms);
  CHECK(head(port, "/v1/blobs/" + sha256(orphan)).status == 404);
  std::this_thread::sleep_for(2500ms);  // more sweeps, the queued job's blob older than the grace
  CHECK(head(port, "/v1/blobs/" + sha256(quad)).status == 200);
  CHECK(stateOf(port, json::parse(r.body)["id"]) == "queued");
  CHECK(metric(port, "lucent_blobs_collected_total") == 1);
}
