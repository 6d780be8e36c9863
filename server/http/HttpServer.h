#pragma once
// The cpp-httplib transport (httplib is included only in HttpServer.cpp). Sized on purpose: a fixed
// pool of HTTP threads with a bounded backlog of accepted connections, read/write timeouts so slow
// clients cannot pin threads for long, bodies capped while they are read (chunked ones included:
// Debian's cpp-httplib 0.11.4 ignores its payload limit for chunked bodies, CVE-2025-46728).
#include <chrono>
#include <cstddef>
#include <memory>
#include <string>

#include "server/http/Routes.h"

namespace lucent::server {

struct HttpServerOptions {
  std::string host = "127.0.0.1";
  int port = 8080;
  int threads = 64;              // > the SSE cap plus a slowloris-sized margin
  std::size_t max_pending = 512; // accepted connections waiting for a thread; past it accept() waits
  std::chrono::seconds read_timeout{5};
  std::chrono::seconds write_timeout{5};
  std::chrono::seconds keep_alive_timeout{5};
  // Requests per connection. 1 by default: cpp-httplib 0.11.4 keeps a connection open after an early
  // answer (413 on an unread body) and would parse the rest of the body as further requests; closing
  // after each answer is the only reliable cut, and loopback connections are cheap.
  int keep_alive_max = 1;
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

private:
  struct Impl;
  std::unique_ptr<Impl> impl_;
};

}  // namespace lucent::server
