#include "server/http/HttpServer.h"

#include <httplib.h>

#include <algorithm>
#include <atomic>
#include <cctype>
#include <condition_variable>
#include <deque>
#include <thread>

#include <sys/socket.h>

namespace lucent::server {

namespace {

// httplib's default ThreadPool queues without bound. This one holds at most `maxPending` accepted
// connections; past that, enqueue() blocks the accept loop, so the kernel's listen backlog absorbs a
// flood instead of our memory.
class BoundedPool final : public httplib::TaskQueue {
public:
  BoundedPool(int threads, std::size_t maxPending) : maxPending_(maxPending) {
    for (int i = 0; i < threads; ++i) threads_.emplace_back([this] { work(); });
  }
  void enqueue(std::function<void()> fn) override {
    std::unique_lock lock(mutex_);
    notFull_.wait(lock, [&] { return jobs_.size() < maxPending_ || shutdown_; });
    if (shutdown_) return;  // closing down: the socket dies with the process
    jobs_.push_back(std::move(fn));
    notEmpty_.notify_one();
  }
  void shutdown() override {
    {
      std::lock_guard lock(mutex_);
      shutdown_ = true;
    }
    notEmpty_.notify_all();
    notFull_.notify_all();
    for (auto& t : threads_) t.join();
  }

private:
  void work() {
    for (;;) {
      std::function<void()> fn;
      {
        std::unique_lock lock(mutex_);
        notEmpty_.wait(lock, [&] { return !jobs_.empty() || shutdown_; });
        if (jobs_.empty()) return;
        fn = std::move(jobs_.front());
        jobs_.pop_front();
        notFull_.notify_one();
      }
      fn();
    }
  }
  std::size_t maxPending_;
  std::mutex mutex_;
  std::condition_variable notEmpty_, notFull_;
  std::deque<std::function<void()>> jobs_;
  std::vector<std::thread> threads_;
  bool shutdown_ = false;
};

std::string lower(std::string s) {
  for (auto& c : s) c = static_cast<char>(std::tolower(static_cast<unsigned char>(c)));
  return s;
}

HttpRequest convert(const httplib::Request& req) {
  HttpRequest r;
  r.method = req.method;
  r.path = req.path;
  for (const auto& [k, v] : req.params) r.query.emplace(k, v);
  for (const auto& [k, v] : req.headers) r.headers.emplace(lower(k), v);
  return r;
}

// Per-request start time for the access log; a request lives on one thread from routing to logging.
thread_local std::chrono::steady_clock::time_point tRequestStart;

// Exposes the listening socket: 0.11.4 listens with a backlog of 5, which turns a burst of connects into
// 1 s SYN retransmits; listen() again on the bound socket raises it.
class Server final : public httplib::Server {
public:
  int listeningSocket() const { return svr_sock_; }
};

}  // namespace

struct HttpServer::Impl {
  Routes& routes;
  Metrics& metrics;
  Logger& log;
  HttpServerOptions options;
  Server svr;
  std::atomic<bool> stopping{false};

  Impl(Routes& r, Metrics& m, Logger& l, HttpServerOptions o) : routes(r), metrics(m), log(l), options(std::move(o)) {
    svr.new_task_queue = [threads = options.threads, pending = options.max_pending] {
      return new BoundedPool(threads, pending);
    };
    svr.set_read_timeout(options.read_timeout);
    svr.set_write_timeout(options.write_timeout);
    svr.set_keep_alive_timeout(options.keep_alive_timeout.count());
    svr.set_keep_alive_max_count(static_cast<std::size_t>(options.keep_alive_max));
    // Content-Length bodies past the cap are refused by httplib itself too (precheck answers first).
    svr.set_payload_max_length(routes.maxBody());

    svr.set_pre_routing_handler([this](const httplib::Request& req, httplib::Response& res) {
      tRequestStart = std::chrono::steady_clock::now();
      HttpRequest r = convert(req);
      if (auto early = routes.precheck(r)) {
        for (auto& h : routes.corsHeaders(r)) early->headers.push_back(std::move(h));
        apply(std::move(*early), res);
        return httplib::Server::HandlerResponse::Handled;
      }
      return httplib::Server::HandlerResponse::Unhandled;
    });

    auto plain = [this](const httplib::Request& req, httplib::Response& res) {
      apply(routes.handle(convert(req)), res);
    };
    svr.Get(".*", plain);
    svr.Delete(".*", plain);
    svr.Options(".*", plain);
    svr.Put(".*", plain);
    svr.Patch(".*", plain);
    // POST bodies are read through a ContentReader so the cap holds for chunked bodies as well.
    svr.Post(".*", [this](const httplib::Request& req, httplib::Response& res, const httplib::ContentReader& reader) {
      HttpRequest r = convert(req);
      const std::size_t cap = routes.maxBody();
      std::string body;
      bool tooLarge = false;
      reader([&](const char* data, std::size_t len) {
        if (body.size() + len > cap) {
          tooLarge = true;
          return false;  // stop reading: the rest of the body is never buffered
        }
        body.append(data, len);
        return true;
      });
      if (tooLarge) {
        HttpResponse e = Routes::error(ApiError(413, "too_large", "request body exceeds " + std::to_string(cap) + " bytes"));
        e.close = true;
        for (auto& h : routes.corsHeaders(r)) e.headers.push_back(std::move(h));
        apply(std::move(e), res);
        return;
      }
      r.body = std::move(body);
      apply(routes.handle(r), res);
    });

    // httplib's own errors (bad request line, URI too long, ...) get the envelope too.
    svr.set_error_handler(httplib::Server::HandlerWithResponse(
        [](const httplib::Request&, httplib::Response& res) {
          if (res.body.empty()) {
            std::string code = res.status == 404   ? "not_found"
                               : res.status == 413 ? "too_large"
                               : res.status == 414 ? "uri_too_long"
                               : res.status >= 500 ? "internal"
                                                   : "bad_request";
            res.set_content(errorEnvelope(code, "request rejected (HTTP " + std::to_string(res.status) + ")"),
                            "application/json");
          }
          return httplib::Server::HandlerResponse::Handled;
        }));
    svr.set_exception_handler([this](const httplib::Request&, httplib::Response& res, std::exception_ptr) {
      res.status = 500;
      res.set_content(errorEnvelope("internal", "internal error"), "application/json");
      log.log(LogLevel::Error, "exception", {});
    });
    svr.set_logger([this](const httplib::Request& req, const httplib::Response& res) {
      metrics.countRequest(res.status);
      double ms = std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - tRequestStart).count();
      // The path only (no query: it may carry an access token), escaped by the JSON encoder.
      log.log(res.status >= 500 ? LogLevel::Warn : LogLevel::Info, "request",
              {{"method", req.method}, {"path", req.path}, {"remote", req.remote_addr}},
              {{"status", res.status}, {"ms", ms}});
    });
  }

  void apply(HttpResponse&& r, httplib::Response& res) {
    res.status = r.status;
    for (const auto& [k, v] : r.headers) res.set_header(k.c_str(), v);
    if (r.close) res.set_header("Connection", "close");
    if (r.stream) {
      auto stream = r.stream;
      res.set_chunked_content_provider(r.content_type, [this, stream](std::size_t, httplib::DataSink& sink) {
        if (stopping) return false;
        std::string out;
        bool more = stream->next(out, std::chrono::milliseconds(1000));
        if (!out.empty() && !sink.write(out.data(), out.size())) return false;
        if (!more) sink.done();
        return true;
      });
    } else if (!r.body.empty() || !r.content_type.empty()) {
      res.set_content(std::move(r.body), r.content_type.c_str());
    }
  }
};

HttpServer::HttpServer(Routes& routes, Metrics& metrics, Logger& log, HttpServerOptions options)
    : impl_(std::make_unique<Impl>(routes, metrics, log, std::move(options))) {}

HttpServer::~HttpServer() { stop(); }

bool HttpServer::bind() {
  if (!impl_->svr.bind_to_port(impl_->options.host.c_str(), impl_->options.port)) return false;
  ::listen(impl_->svr.listeningSocket(), SOMAXCONN);
  return true;
}

void HttpServer::run() { impl_->svr.listen_after_bind(); }

void HttpServer::stop() {
  impl_->stopping = true;
  impl_->svr.stop();
}

}  // namespace lucent::server
