#pragma once
// The cpp-httplib transport (httplib is included only in HttpServer.cpp). httplib accepts and parses;
// around it: an epoll front (ConnectionReactor) holds every connection until its request header is
// complete, so idle and slowloris connections hold no thread; a fixed pool of HTTP workers with a
// bounded backlog answers complete requests; read/write timeouts so slow clients cannot pin workers for
// long; bodies capped while they are read (chunked ones included: Debian's cpp-httplib 0.11.4 ignores
// its payload limit for chunked bodies, CVE-2025-46728); a token-bucket rate limit on submissions. Blob
// uploads and GLB jobs (Routes::streamsBody) hand their body to the route as it arrives, and
// `Expect: 100-continue` is answered after the header checks, so a refused upload is never sent.
#include <chrono>
#include <cstddef>
#include <memory>
#include <string>

#include "server/http/ConnectionReactor.h"
#include "server/http/RateLimiter.h"
#include "server/http/Routes.h"

namespace lucent::server {

struct HttpServerOptions {
  std::string host = "127.0.0.1";
  int port = 8080;
  int threads = 64;              // HTTP workers: > the SSE cap plus room for concurrent requests
  std::size_t max_pending = 512; // complete requests waiting for a worker; past it the front answers 503
  std::chrono::seconds read_timeout{5};   // per body read on a worker
  std::chrono::seconds write_timeout{5};  // per response write (an SSE reader that stops reading ends)
  // A request body must arrive within body_timeout plus one second per min_body_rate bytes of it: a
  // minimum average rate, so a 256 MiB blob upload has time (60 s + 1024 s at the default) while a body
  // dripped one byte per read timeout holds a worker for body_timeout at most.
  std::chrono::seconds body_timeout{60};
  std::size_t min_body_rate = 256 * 1024;  // bytes per second
  // Requests per connection. A connection whose body was not read to its end (an early 413/401/429)
  // is closed whatever this says: httplib 0.11.4 would parse the unread body as further requests.
  int keep_alive_max = 1;
  ConnectionLimits connections;  // per-address cap, header and keep-alive timeouts (ConnectionReactor.h)
  RateLimit rate_limit;          // submissions: POST /v1/jobs and POST /v1/validate; off by default
  bool rate_limit_by_token = false;  // buckets keyed by the bearer token (set with --token-file), else address
  // A file body (a finished image) is read and sent in pieces of this many bytes: memory per download
  // is one piece, not the file (a 3840x2160 EXR is ~40 MB).
  std::size_t file_piece = 64 * 1024;
};

class HttpServer {
public:
  HttpServer(Routes& routes, Metrics& metrics, Logger& log, HttpServerOptions options);
  ~HttpServer();
  HttpServer(const HttpServer&) = delete;
  HttpServer& operator=(const HttpServer&) = delete;

  bool bind();  // false if the address cannot be bound
  void run();   // blocks until stop()
  void stop();  // thread-safe, callable from a signal-watching thread

  const ConnectionStats& connectionStats() const;

private:
  struct Impl;
  std::unique_ptr<Impl> impl_;
};

}  // namespace lucent::server
