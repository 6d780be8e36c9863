// lucentd: flags, signals and wiring. Everything else lives in api/, jobs/ and http/.
#include <CLI/CLI.hpp>
#include <signal.h>

#include <chrono>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <optional>
#include <sstream>
#include <thread>

#include "renderer/core/Allocator.h"
#include "renderer/core/MemoryBudget.h"
#include "server/api/Api.h"
#include "server/assets/BlobCache.h"
#include "server/assets/BlobStore.h"
#include "server/http/HttpBlobSource.h"
#include "server/http/HttpServer.h"
#include "server/http/Routes.h"
#include "server/jobs/BlobCollector.h"
#include "server/jobs/JobQueue.h"
#include "server/jobs/JobService.h"
#include "server/jobs/Metrics.h"
#include "server/jobs/ResultStore.h"
#include "server/jobs/StorageHealth.h"
#include "server/jobs/WorkerPool.h"
#include "server/jobs/redis/RedisQueue.h"    // --queue redis:// (issue 9)
#include "server/jobs/redis/RedisWorkers.h"

namespace fs = std::filesystem;
using namespace lucent::server;

namespace {

std::string readToken(const std::string& file) {
  std::ifstream in(file);
  if (!in) throw std::runtime_error("cannot read --token-file " + file);
  std::stringstream ss;
  ss << in.rdbuf();
  std::string t = ss.str();
  while (!t.empty() && (t.back() == '\n' || t.back() == '\r' || t.back() == ' ')) t.pop_back();
  if (t.size() < 16) throw std::runtime_error("--token-file: the token must be at least 16 characters");
  for (unsigned char c : t)
    if (c < 0x21 || c > 0x7e) throw std::runtime_error("--token-file: the token must be printable ASCII");
  return t;
}

// "90", "90s", "30m", "24h", "7d" -> seconds; nullopt when malformed.
std::optional<std::chrono::seconds> parseDuration(const std::string& text) {
  if (text.empty()) return std::nullopt;
  std::size_t used = 0;
  long long n = 0;
  try {
    n = std::stoll(text, &used);
  } catch (const std::exception&) {
    return std::nullopt;
  }
  const std::string unit = text.substr(used);
  long long scale = unit.empty() || unit == "s" ? 1 : unit == "m" ? 60 : unit == "h" ? 3600 : unit == "d" ? 86400 : 0;
  if (scale == 0 || n < 0 || n > (1ll << 40) / scale) return std::nullopt;
  return std::chrono::seconds(n * scale);
}

}  // namespace

int main(int argc, char** argv) {
  lucent::retainLargeAllocations();
  CLI::App app{"lucentd: the Lucent render server"};
  std::string host = "127.0.0.1", data = "./lucent-data", assets = ".", queueUrl = "embedded", role = "all";
  int keepAlive = 1, keepAliveTimeout = 5, headerTimeout = 10;
  std::size_t maxConnections = 4096, maxPerAddress = 128;
  std::string rateLimit = "off";
  int port = 8080, workers = 1, threads = 0, httpThreads = 64, maxStreams = 16, publishMs = 250, checkpointMs = 2000;
  std::size_t previewPixels = WorkerOptions{}.preview_pixels;
  std::size_t maxQueue = 1000, maxBody = 8u << 20;
  std::string tokenFile, logLevel = "info", maxJobMemory;
  std::vector<std::string> cors;
  ServiceLimits limits;
  std::uint64_t maxStoreBytes = 0, maxBlobBytes = 256ull << 20, blobCacheBytes = 8ull << 30;
  std::string blobGrace = "24h", apiUrl;
  app.add_option("--host", host, "address to bind (default 127.0.0.1: loopback only)");
  app.add_option("--port", port, "TCP port")->check(CLI::Range(1, 65535));
  app.add_option("--data", data, "folder for the job database and images");
  app.add_option("--assets", assets, "folder scene `file` paths resolve in (and may not escape)");
  app.add_option("--workers", workers, "render workers (a job already uses every core)")->check(CLI::Range(0, 64));
  app.add_option("--queue", queueUrl, "embedded | redis://HOST:PORT");
  app.add_option("--role", role, "all | api | worker")->check(CLI::IsMember({"all", "api", "worker"}));
  app.add_option("--threads", threads, "render threads per job (0 = all cores)")->check(CLI::Range(0, 1024));
  app.add_option("--http-threads", httpThreads, "HTTP threads")->check(CLI::Range(4, 1024));
  app.add_option("--max-streams", maxStreams, "concurrent event streams (503 past it)")->check(CLI::Range(1, 1000));
  app.add_option("--max-queue", maxQueue, "queued jobs before 503")->check(CLI::Range(1, 1000000));
  app.add_option("--max-body", maxBody, "request body bytes (413 past it)")->check(CLI::Range(1024, 64 << 20));
  app.add_option("--max-width", limits.parse.max_dimension, "film width/height limit")->check(CLI::Range(1, 8192));
  app.add_option("--max-pixels", limits.parse.max_pixels, "film pixel limit");
  app.add_option("--max-spp", limits.parse.max_spp, "samples per pixel limit")->check(CLI::Range(1, 1 << 20));
  app.add_option("--max-triangles", limits.parse.max_triangles, "triangle limit");
  app.add_option("--max-job-memory", maxJobMemory,
                 "memory budget of one job: bytes, or with KiB/MiB/GiB (default: half of this machine's memory); "
                 "a job estimated over it is refused with 422 over_memory_budget");
  app.add_option("--publish-ms", publishMs, "minimum milliseconds between partial images")->check(CLI::Range(10, 60000));
  app.add_option("--preview-pixels", previewPixels,
                 "largest partial image in pixels (bigger films are previewed box-filtered; the final image is full size)")
      ->check(CLI::Range(std::size_t(1024), std::size_t(1) << 26));
  app.add_option("--checkpoint-ms", checkpointMs, "minimum milliseconds between film checkpoints")
      ->check(CLI::Range(100, 3600000));
  app.add_option("--keep-alive", keepAlive, "requests per connection (1: close after each answer)")
      ->check(CLI::Range(1, 1000));
  app.add_option("--keep-alive-timeout", keepAliveTimeout, "seconds a kept-alive connection may idle between requests")
      ->check(CLI::Range(1, 3600));
  app.add_option("--header-timeout", headerTimeout,
                 "seconds a connection has to send its whole request header (from accept, or from its first byte "
                 "after a keep-alive pause)")
      ->check(CLI::Range(1, 3600));
  app.add_option("--max-connections", maxConnections, "open connections in all (clamped below the file limit)")
      ->check(CLI::Range(16, 1 << 20));
  app.add_option("--max-connections-per-address", maxPerAddress, "open connections per client address")
      ->check(CLI::Range(1, 1 << 20));
  app.add_option("--rate-limit", rateLimit,
                 "submissions per client: N/s,BURST token bucket keyed by token (or address), 429 past it; off");
  app.add_option("--token-file", tokenFile,
                 "require `Authorization: Bearer <token>` (file holds the token); --role worker: sent to --api-url");
  app.add_option("--cors-origin", cors, "allowed CORS origin (repeatable; none by default)");
  app.add_option("--max-store-bytes", maxStoreBytes, "quota of the blob store (PUT /v1/blobs; 507 past it; 0 = none)")
      ->transform(CLI::AsSizeValue(false));
  app.add_option("--max-blob-bytes", maxBlobBytes, "one blob or GLB job (413 past it)")
      ->transform(CLI::AsSizeValue(false));
  app.add_option("--blob-grace", blobGrace,
                 "a blob no job references is removed this long after its last upload or use (90s, 30m, 24h, 7d)");
  app.add_option("--api-url", apiUrl,
                 "--role worker: the API whose blob store the jobs' assets are fetched from (http://HOST:PORT)");
  app.add_option("--blob-cache-bytes", blobCacheBytes,
                 "--role worker: bound of the local cache of fetched blobs (<data>/blob-cache)")
      ->transform(CLI::AsSizeValue(false));
  app.add_option("--log-level", logLevel, "debug | info | warn | error | off")
      ->check(CLI::IsMember({"debug", "info", "warn", "error", "off"}));
  try {
    app.parse(argc, argv);
  } catch (const CLI::ParseError& e) {
    return app.exit(e) == 0 ? 0 : 2;
  }
  limits.max_body = maxBody;
  limits.parse.max_job_memory = lucent::defaultJobMemoryBudget();
  if (!maxJobMemory.empty()) {
    const auto parsed = lucent::parseByteSize(maxJobMemory);
    if (!parsed) {
      std::fprintf(stderr, "error: --max-job-memory must be a byte count such as 1073741824, 512MiB or 2GiB\n");
      return 2;
    }
    limits.parse.max_job_memory = *parsed;
  }
  limits.parse.max_pixels = std::min<std::int64_t>(limits.parse.max_pixels, lucent::limits::kMaxPixels);
  limits.parse.max_triangles = std::min(limits.parse.max_triangles, lucent::limits::kMaxTriangles);

  Logger log(*parseLogLevel(logLevel));
  const std::optional<std::chrono::seconds> grace = parseDuration(blobGrace);
  if (!grace || grace->count() < 1) {
    std::fprintf(stderr, "error: --blob-grace must be a duration of at least 1 s (90s, 30m, 24h, 7d)\n");
    return 2;
  }
  if (maxBlobBytes < 1) {
    std::fprintf(stderr, "error: --max-blob-bytes must be at least 1 byte\n");
    return 2;
  }
  const auto rate = parseRateLimit(rateLimit);
  if (!rate) {
    std::fprintf(stderr, "error: --rate-limit must be off, N/s or N/s,BURST (N > 0, BURST >= 1)\n");
    return 2;
  }
  // Every connection is a descriptor: raise the soft limit to the hard one, and keep the connection cap
  // below it with room for the database, images and queue sockets.
  const long files = raiseFileLimit();
  const std::size_t fileCap = static_cast<std::size_t>(std::max(16L, files - 128));
  if (maxConnections > fileCap) {
    log.log(LogLevel::Warn, "max_connections_clamped", {},
            {{"requested", static_cast<double>(maxConnections)}, {"file_limit", static_cast<double>(files)},
             {"max_connections", static_cast<double>(fileCap)}});
    maxConnections = fileCap;
  }
  const bool redisQueue = queueUrl.rfind("redis://", 0) == 0;
  RedisQueueOptions redisOptions;
  if (redisQueue) {
    try {
      redisOptions = redisQueueOptions(queueUrl, maxQueue);
    } catch (const std::invalid_argument& e) {
      std::fprintf(stderr, "error: --queue: %s\n", e.what());
      return 2;
    }
  } else if (queueUrl != "embedded") {
    std::fprintf(stderr, "error: --queue must be embedded or redis://HOST:PORT\n");
    return 2;
  }
  if (role != "all" && !redisQueue) {
    std::fprintf(stderr, "error: --role %s needs a shared queue (--queue redis://HOST:PORT)\n", role.c_str());
    return 2;
  }
  if (!apiUrl.empty() && role != "worker") {
    std::fprintf(stderr, "error: --api-url is for --role worker (the API serves its own blobs)\n");
    return 2;
  }
  for (const auto& o : cors)
    for (unsigned char c : o)
      if (c < 0x21 || c > 0x7e) {
        std::fprintf(stderr, "error: --cors-origin must be printable ASCII without spaces\n");
        return 2;
      }

  // Block the termination signals in every thread; one thread waits for them and stops the server.
  sigset_t sigs;
  sigemptyset(&sigs);
  sigaddset(&sigs, SIGINT);
  sigaddset(&sigs, SIGTERM);
  pthread_sigmask(SIG_BLOCK, &sigs, nullptr);
  signal(SIGPIPE, SIG_IGN);

  try {
    fs::create_directories(data);
    std::error_code ec;
    // A worker resolves scene files in --assets only when it is given one: the farm's workers need no
    // files of their own (jobs name their files in an "assets" manifest, fetched from the API).
    fs::path assetsDir;
    if (role != "worker" || app.count("--assets") > 0) {
      assetsDir = fs::weakly_canonical(fs::absolute(assets), ec);
      if (ec || !fs::is_directory(assetsDir)) throw std::runtime_error("--assets " + assets + " is not a folder");
    }
    std::optional<std::string> token;
    if (!tokenFile.empty()) token = readToken(tokenFile);

    Metrics metrics;
    StorageHealthOptions so;
    so.root = fs::path(data);
    StorageHealth storage(log, so);
    // The farm's workers write tile films to the spool (docs/scale-out.md): its own health, whose free
    // space is the spool's.
    StorageHealthOptions spoolOptions;
    spoolOptions.root = redisOptions.spool.empty() ? fs::path(data) : fs::path(redisOptions.spool);
    std::optional<StorageHealth> spoolHealth;
    if (redisQueue) spoolHealth.emplace(log, spoolOptions);
    EmbeddedQueueOptions qo;
    qo.database = (fs::path(data) / "jobs.sqlite").string();
    qo.max_queued = maxQueue;
    qo.storage = &storage;
    std::unique_ptr<JobQueue> queue = redisQueue ? makeRedisQueue(redisOptions) : makeEmbeddedQueue(qo);
    if (role == "worker") {
      // A worker serves no HTTP: it renders sample ranges of the shared queue until SIGINT/SIGTERM;
      // the range it is rendering then goes back to the queue for another worker.
      JobService service(*queue, assetsDir, limits);
      std::unique_ptr<HttpBlobSource> source;
      std::shared_ptr<BlobCache> cache;
      if (!apiUrl.empty()) {
        try {
          source = std::make_unique<HttpBlobSource>(apiUrl, token);
        } catch (const std::invalid_argument& e) {
          std::fprintf(stderr, "error: --api-url: %s\n", e.what());
          return 2;
        }
        cache = std::make_shared<BlobCache>(fs::path(data) / "blob-cache", blobCacheBytes, maxBlobBytes, *source);
      } else {
        // Jobs with an assets manifest then go back to the queue for a worker that has one.
        log.log(LogLevel::Warn, "no_api_url", {{"effect", "jobs that name blobs are left to other workers"}});
      }
      RedisWorkers passWorkers(redisOptions, workers, threads, service.parseOptions(), log, cache, &*spoolHealth);
      log.log(LogLevel::Info, "worker_started", {{"queue", queueUrl}, {"api", apiUrl}},
              {{"workers", workers}, {"blob_cache_bytes", double(blobCacheBytes)}});
      int sig = 0;
      sigwait(&sigs, &sig);
      log.log(LogLevel::Info, "shutdown", {{"signal", sig == SIGINT ? "SIGINT" : "SIGTERM"}});
      passWorkers.stop();
      return 0;
    }

    ResultStore store{fs::path(data)};
    BlobStoreOptions bo;
    bo.root = fs::path(data) / "blobs";
    bo.max_store_bytes = maxStoreBytes;
    bo.max_blob_bytes = maxBlobBytes;
    bo.on_write_failure = [&log, &storage](const StorageFull& e) {
      log.log(LogLevel::Warn, "blob_write_failed", {{"reason", std::string(storageFullReasonName(e.reason()))},
                                                    {"error", e.what()}});
      // The disk's refusal (not the quota's) is storage failing: /healthz and lucent_storage_* show it;
      // the probe sees the area healthy again once a write in --data passes.
      if (e.reason() != StorageFull::Reason::Quota)
        storage.failed(StorageArea::Blobs, e.reason() == StorageFull::Reason::NoSpace ? "disk_full" : "io_error",
                       e.what());
    };
    bo.on_write_success = [&storage] { storage.succeeded(StorageArea::Blobs); };
    BlobStore blobs(bo);
    JobService service(*queue, assetsDir, limits, &blobs);
    BlobCollectorOptions gco;
    gco.grace = *grace;
    BlobCollector collector(service, blobs, log, gco);
    collector.start();

    RoutesOptions ro;
    ro.token = token;
    ro.cors_origins = cors;
    ro.max_streams = maxStreams;
    ro.storage = &storage;
    Routes routes(service, store, metrics, log, ro);

    HttpServerOptions ho;
    ho.host = host;
    ho.port = port;
    ho.keep_alive_max = keepAlive;
    ho.connections.max_connections = maxConnections;
    ho.connections.max_per_address = maxPerAddress;
    ho.connections.header_timeout = std::chrono::seconds(headerTimeout);
    ho.connections.keep_alive_timeout = std::chrono::seconds(keepAliveTimeout);
    ho.rate_limit = *rate;
    ho.rate_limit_by_token = ro.token.has_value();
    ho.threads = std::max(httpThreads, maxStreams + 8);  // streams must never take every thread
    HttpServer http(routes, metrics, log, ho);
    if (!http.bind()) throw std::runtime_error("cannot bind " + host + ":" + std::to_string(port));

    WorkerOptions wo;
    wo.workers = redisQueue ? 0 : workers;  // on Redis the pass workers below render (split jobs)
    wo.threads_per_job = threads;
    wo.parse = service.parseOptions();
    wo.publish_interval = std::chrono::milliseconds(publishMs);
    wo.checkpoint_interval = std::chrono::milliseconds(checkpointMs);
    wo.preview_pixels = previewPixels;
    wo.storage = &storage;
    WorkerPool pool(*queue, store, metrics, log, wo);
    queue->onCancelRequested([&pool](const std::string& id) { pool.cancelLocal(id); });
    std::unique_ptr<RedisWorkers> passWorkers;
    if (redisQueue && role == "all")
      passWorkers =
          std::make_unique<RedisWorkers>(redisOptions, workers, threads, service.parseOptions(), log, nullptr,
                                         &*spoolHealth);

    std::thread signalWaiter([&] {
      int sig = 0;
      sigwait(&sigs, &sig);
      log.log(LogLevel::Info, "shutdown", {{"signal", sig == SIGINT ? "SIGINT" : "SIGTERM"}});
      http.stop();
    });
    log.log(LogLevel::Info, "listening", {{"host", host}, {"data", data}, {"assets", assetsDir.string()}},
            {{"port", port}, {"workers", workers}, {"blobs", double(blobs.count())},
             {"blob_bytes", double(blobs.bytes())}, {"max_job_memory", double(limits.parse.max_job_memory)}});
    http.run();
    // Stopped (by a signal, or the listener failed): wake the waiter if it is still waiting.
    if (signalWaiter.joinable()) {
      pthread_kill(signalWaiter.native_handle(), SIGTERM);
      signalWaiter.join();
    }
    collector.stop();
    queue->shutdown();
    if (passWorkers) passWorkers->stop();
    pool.stop();  // running jobs go back to the queue and resume from their checkpoint next time
    log.log(LogLevel::Info, "stopped", {});
  } catch (const std::exception& e) {
    std::fprintf(stderr, "error: %s\n", e.what());
    return 1;
  }
  return 0;
}
