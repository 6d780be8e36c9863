// libFuzzer over the job routes' request handling (server/http/Routes.cpp) without sockets: the input is
// "METHOD TARGET\n" + header lines + "\n" + body. Build: -DLUCENT_FUZZ=ON with clang (see
// server/CMakeLists.txt); run: build-fuzz/bin/http_fuzzer -max_total_time=600 tests/fuzz/corpus/http
// Invariants: no crash/sanitizer report, every answer is a known status, every error body is the envelope.
#include <cstdint>
#include <cstdlib>
#include <filesystem>
#include <memory>
#include <string>
#include <unistd.h>

#include "server/http/Routes.h"
#include "server/jobs/JobQueue.h"

using namespace lucent::server;

namespace {

struct World {
  std::filesystem::path dir;
  Metrics metrics;
  Logger log{LogLevel::Off};
  std::unique_ptr<ResultStore> store;
  std::unique_ptr<BlobStore> blobs;
  std::unique_ptr<JobQueue> queue;
  std::unique_ptr<JobService> service;
  std::unique_ptr<Routes> routes;
  World() {
    dir = std::filesystem::temp_directory_path() / ("lucent-http-fuzz-" + std::to_string(::getpid()));
    std::filesystem::create_directories(dir);
    store = std::make_unique<ResultStore>(dir);
    EmbeddedQueueOptions qo;
    qo.database = (dir / "jobs.sqlite").string();
    qo.max_queued = 64;  // no workers: the queue fills, then submissions are 503s
    queue = makeEmbeddedQueue(qo);
    ServiceLimits limits;
    limits.max_body = 1 << 20;
    limits.parse.max_dimension = 256;
    limits.parse.max_spp = 64;
    // Blob uploads and GLB jobs: small limits, so a long run cannot fill the disk (507 past the quota).
    blobs = std::make_unique<BlobStore>(BlobStoreOptions{dir / "blobs", 4 << 20, 256 << 10, {}});
    service = std::make_unique<JobService>(*queue, dir, limits, blobs.get());
    RoutesOptions ro;
    ro.max_streams = 4;
    routes = std::make_unique<Routes>(*service, *store, metrics, log, ro);
  }
  ~World() {
    std::error_code ec;
    std::filesystem::remove_all(dir, ec);
  }
};

World& world() {
  static World w;
  return w;
}

std::string decode(const std::string& s) {
  std::string out;
  for (std::size_t i = 0; i < s.size(); ++i) {
    if (s[i] == '%' && i + 2 < s.size() && std::isxdigit(static_cast<unsigned char>(s[i + 1])) &&
        std::isxdigit(static_cast<unsigned char>(s[i + 2]))) {
      out += static_cast<char>(std::stoi(s.substr(i + 1, 2), nullptr, 16));
      i += 2;
    } else {
      out += s[i] == '+' ? ' ' : s[i];
    }
  }
  return out;
}

HttpRequest parse(const std::string& in) {
  HttpRequest r;
  std::size_t eol = in.find('\n');
  std::string first = in.substr(0, eol);
  std::size_t sp = first.find(' ');
  r.method = first.substr(0, sp);
  std::string target = sp == std::string::npos ? "/" : first.substr(sp + 1);
  std::size_t q = target.find('?');
  r.path = decode(target.substr(0, q));
  if (q != std::string::npos) {
    std::string query = target.substr(q + 1);
    for (std::size_t start = 0; start <= query.size();) {
      std::size_t amp = query.find('&', start);
      std::string kv = query.substr(start, amp == std::string::npos ? std::string::npos : amp - start);
      std::size_t eq = kv.find('=');
      r.query.emplace(decode(kv.substr(0, eq)), eq == std::string::npos ? "" : decode(kv.substr(eq + 1)));
      if (amp == std::string::npos) break;
      start = amp + 1;
    }
  }
  std::size_t pos = eol == std::string::npos ? in.size() : eol + 1;
  while (pos < in.size()) {
    std::size_t end = in.find('\n', pos);
    std::string line = in.substr(pos, end == std::string::npos ? std::string::npos : end - pos);
    pos = end == std::string::npos ? in.size() : end + 1;
    if (line.empty()) break;
    std::size_t colon = line.find(':');
    std::string name = line.substr(0, colon);
    for (auto& c : name) c = static_cast<char>(std::tolower(static_cast<unsigned char>(c)));
    r.headers.emplace(name, colon == std::string::npos ? "" : line.substr(colon + 1));
  }
  r.body = in.substr(std::min(pos, in.size()));
  return r;
}

}  // namespace

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  if (size > (1 << 20)) return 0;
  HttpRequest req = parse(std::string(reinterpret_cast<const char*>(data), size));
  HttpResponse res = world().routes->handle(req);
  static const int known[] = {200, 201, 202, 204, 400, 401, 404, 405, 411, 413, 415, 422, 424, 431, 500, 503, 507};
  bool ok = false;
  for (int k : known) ok |= res.status == k;
  if (!ok || res.status == 500) std::abort();  // an unexpected status or an internal error is a bug
  if (res.status >= 400 && res.body.rfind("{\"error\":{", 0) != 0) std::abort();
  if (res.stream) {
    std::string chunk;
    res.stream->next(chunk, std::chrono::milliseconds(0));
  }
  return 0;
}
