#include "server/http/HttpServer.h"

#include <httplib.h>

#include <algorithm>
#include <atomic>
#include <cctype>
#include <condition_variable>
#include <deque>
#include <thread>

#include <poll.h>
#include <sys/eventfd.h>
#include <sys/socket.h>
#include <unistd.h>

#include <charconv>
#include <cstring>
#include <string_view>

namespace lucent::server {

namespace {

using Clock = std::chrono::steady_clock;

// The HTTP workers: a fixed number of threads answering connections whose request header is complete.
// At most `maxPending` wait for a thread; past that tryPush() refuses and the front answers 503, so
// neither the front nor the accept loop ever blocks on a busy pool.
class HttpWorkers {
public:
  using Serve = std::function<void(std::unique_ptr<Connection>)>;
  HttpWorkers(int threads, std::size_t maxPending, Serve serve) : maxPending_(maxPending), serve_(std::move(serve)) {
    for (int i = 0; i < threads; ++i) threads_.emplace_back([this] { work(); });
  }
  ~HttpWorkers() { shutdown(); }
  bool tryPush(std::unique_ptr<Connection>& conn) {
    {
      std::lock_guard lock(mutex_);
      if (shutdown_ || jobs_.size() >= maxPending_) return false;
      jobs_.push_back(std::move(conn));
    }
    cv_.notify_one();
    return true;
  }
  void shutdown() {
    {
      std::lock_guard lock(mutex_);
      if (shutdown_ && threads_.empty()) return;
      shutdown_ = true;
    }
    cv_.notify_all();
    for (auto& t : threads_) t.join();
    threads_.clear();
    jobs_.clear();
  }

private:
  void work() {
    for (;;) {
      std::unique_ptr<Connection> conn;
      {
        std::unique_lock lock(mutex_);
        cv_.wait(lock, [&] { return !jobs_.empty() || shutdown_; });
        if (shutdown_) return;  // queued connections close with the pool
        conn = std::move(jobs_.front());
        jobs_.pop_front();
      }
      serve_(std::move(conn));
    }
  }
  std::size_t maxPending_;
  Serve serve_;
  std::mutex mutex_;
  std::condition_variable cv_;
  std::deque<std::unique_ptr<Connection>> jobs_;
  std::vector<std::thread> threads_;
  bool shutdown_ = false;
};

// httplib's accept loop hands each accepted socket to its TaskQueue. The task (process_and_close_socket,
// overridden below) only admits the socket into the epoll front, so it runs inline on the accept thread:
// a connection refused by the cap costs no thread and no queue entry.
class InlineQueue final : public httplib::TaskQueue {
public:
  void enqueue(std::function<void()> fn) override { fn(); }
  void shutdown() override {}
};

// httplib::Stream over a Connection whose header the front has already read: the buffered bytes are
// served first, then the socket (non-blocking; every wait is a poll() bounded by the read or write
// timeout that also wakes on `stopFd`, so a stopping server never waits for a slow peer).
class ConnectionStream final : public httplib::Stream {
public:
  ConnectionStream(Connection& conn, int stopFd, std::chrono::milliseconds readTimeout,
                   std::chrono::milliseconds writeTimeout, std::chrono::milliseconds bodyTimeout,
                   std::size_t minBodyRate, ConnectionStats& stats)
      : conn_(conn),
        stopFd_(stopFd),
        readTimeout_(readTimeout),
        writeTimeout_(writeTimeout),
        readDeadline_(Clock::now() + bodyTimeout),
        minBodyRate_(std::max<std::size_t>(1, minBodyRate)),
        stats_(stats) {}

  bool is_readable() const override { return pos_ < conn_.buffer.size() || wait(POLLIN, readWait()); }
  bool is_writable() const override { return wait(POLLOUT, writeTimeout_); }

  ssize_t read(char* ptr, size_t size) override {
    if (pos_ >= conn_.buffer.size() && !fill()) return failed_ ? -1 : 0;
    const std::size_t n = std::min(size, conn_.buffer.size() - pos_);
    std::memcpy(ptr, conn_.buffer.data() + pos_, n);
    pos_ += n;
    consumed_ += n;
    return static_cast<ssize_t>(n);
  }
  ssize_t write(const char* ptr, size_t size) override {
    for (;;) {
      ssize_t n = ::send(conn_.fd(), ptr, size, MSG_NOSIGNAL);
      if (n >= 0) return n;
      if (errno == EINTR) continue;
      if (errno != EAGAIN && errno != EWOULDBLOCK) return -1;
      if (!wait(POLLOUT, writeTimeout_)) {
        if (!timedOut_) stats_.timeout_write.fetch_add(1);
        timedOut_ = true;
        return -1;
      }
    }
  }
  void get_remote_ip_and_port(std::string& ip, int& port) const override {
    ip = conn_.peer();
    port = conn_.peerPort();
  }
  void get_local_ip_and_port(std::string& ip, int& port) const override {
    ip.clear();
    port = 0;
    socketAddress(conn_.fd(), false, ip, port);
  }
  socket_t socket() const override { return conn_.fd(); }

  std::size_t consumed() const { return consumed_; }  // bytes handed to httplib (header included)
  bool failed() const { return failed_ || timedOut_; }
  // Drops what httplib read; the rest (a pipelined request) stays for the front.
  void keepUnread() { conn_.buffer.erase(0, pos_); }

private:
  // A read waits at most the read timeout, and never past the whole-body deadline, which every byte read
  // moves on by 1 / min_body_rate seconds: a body dripped one byte per read timeout cannot hold a worker
  // for long, a large one sent at a sane rate has all the time it needs.
  std::chrono::milliseconds readWait() const {
    const auto earned = std::chrono::milliseconds(consumed_ * 1000 / minBodyRate_);
    auto left = std::chrono::duration_cast<std::chrono::milliseconds>(readDeadline_ + earned - Clock::now());
    return std::max(std::chrono::milliseconds(0), std::min(readTimeout_, left));
  }
  // Waits for `events` on the socket; false on timeout, on stop, or when the peer is gone for a read.
  bool wait(short events, std::chrono::milliseconds timeout) const {
    pollfd fds[2] = {{conn_.fd(), events, 0}, {stopFd_, POLLIN, 0}};
    const auto deadline = Clock::now() + timeout;
    for (;;) {
      const auto left = std::chrono::duration_cast<std::chrono::milliseconds>(deadline - Clock::now()).count();
      int n = ::poll(fds, 2, static_cast<int>(std::max<long long>(0, left)));
      if (n < 0 && errno == EINTR) continue;
      if (n <= 0 || (fds[1].revents & POLLIN)) return false;
      return fds[0].revents != 0;  // ready, or an error/hangup that the next call reports
    }
  }
  // Refills the buffer from the socket; false at EOF, on error or timeout (failed_ set for the latter).
  bool fill() {
    conn_.buffer.clear();
    pos_ = 0;
    char chunk[65536];
    for (;;) {
      ssize_t n = ::recv(conn_.fd(), chunk, sizeof chunk, 0);
      if (n > 0) {
        conn_.buffer.assign(chunk, static_cast<std::size_t>(n));
        return true;
      }
      if (n == 0) return false;
      if (errno == EINTR) continue;
      if (errno != EAGAIN && errno != EWOULDBLOCK) {
        failed_ = true;
        return false;
      }
      if (!wait(POLLIN, readWait())) {
        if (!timedOut_) stats_.timeout_body.fetch_add(1);
        timedOut_ = true;
        return false;
      }
    }
  }

  Connection& conn_;
  int stopFd_;
  std::chrono::milliseconds readTimeout_, writeTimeout_;
  Clock::time_point readDeadline_;
  std::size_t minBodyRate_;
  ConnectionStats& stats_;
  std::size_t pos_ = 0;
  std::size_t consumed_ = 0;
  bool failed_ = false;
  bool timedOut_ = false;
};

// Framing of a request body from its header block: the declared length, or chunked.
struct BodyFraming {
  std::size_t length = 0;
  bool chunked = false;
  bool unknown = false;  // a Content-Length we cannot read: httplib answers 400, the connection closes
};

BodyFraming bodyFraming(std::string_view header) {
  BodyFraming f;
  std::size_t at = 0;
  while ((at = header.find('\n', at)) != std::string_view::npos) {
    ++at;
    std::size_t eol = header.find('\n', at);
    std::string_view line = header.substr(at, eol == std::string_view::npos ? std::string_view::npos : eol - at);
    auto colon = line.find(':');
    if (colon == std::string_view::npos) continue;
    std::string name(line.substr(0, colon));
    for (auto& c : name) c = static_cast<char>(std::tolower(static_cast<unsigned char>(c)));
    std::string_view value = line.substr(colon + 1);
    while (!value.empty() && (value.front() == ' ' || value.front() == '\t')) value.remove_prefix(1);
    while (!value.empty() && (value.back() == '\r' || value.back() == ' ' || value.back() == '\t')) value.remove_suffix(1);
    if (name == "transfer-encoding") f.chunked = true;
    if (name == "content-length") {
      std::size_t n = 0;
      auto [p, ec] = std::from_chars(value.data(), value.data() + value.size(), n);
      if (ec != std::errc() || p != value.data() + value.size()) f.unknown = true;
      else f.length = n;
    }
  }
  return f;
}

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

// httplib::Server with its accept loop feeding the epoll front and its request processing driven by the
// workers. 0.11.4 allows exactly this: process_and_close_socket is a (private) virtual, and
// process_request (protected) runs one request on any httplib::Stream.
class Server final : public httplib::Server {
public:
  // 0.11.4 listens with a backlog of 5, which turns a burst of connects into 1 s SYN retransmits;
  // listen() again on the bound socket raises it.
  int listeningSocket() const { return svr_sock_; }
  std::function<void(int)> onAccepted;
  bool serveOne(httplib::Stream& strm, bool closeConnection, bool& connectionClosed) {
    return process_request(strm, closeConnection, connectionClosed, nullptr);
  }

private:
  bool process_and_close_socket(socket_t sock) override {
    onAccepted(sock);
    return true;
  }
};

// Per-request state of the worker thread: the start time for the access log, and whether the answer
// told the client to close (an early answer that left a body unread, for one).
thread_local Clock::time_point tRequestStart;
thread_local bool tAnswerCloses = false;
thread_local bool tContinued = false;  // the request's 100-continue handler let it through

}  // namespace

struct HttpServer::Impl {
  Routes& routes;
  Metrics& metrics;
  Logger& log;
  HttpServerOptions options;
  ConnectionStats stats;
  RateLimiter limiter;
  Server svr;
  std::atomic<bool> stopping{false};
  int stopFd = -1;  // eventfd, readable once stopping: wakes every worker blocked on a peer
  std::unique_ptr<ConnectionReactor> front;
  std::unique_ptr<HttpWorkers> workers;

  Impl(Routes& r, Metrics& m, Logger& l, HttpServerOptions o)
      : routes(r), metrics(m), log(l), options(std::move(o)), limiter(options.rate_limit) {
    stopFd = ::eventfd(0, EFD_CLOEXEC | EFD_NONBLOCK);
    if (stopFd < 0) throw std::runtime_error("eventfd failed");
    front = std::make_unique<ConnectionReactor>(options.connections, stats, [this](std::unique_ptr<Connection>& c) {
      return workers->tryPush(c);
    });
    workers = std::make_unique<HttpWorkers>(options.threads, options.max_pending,
                                            [this](std::unique_ptr<Connection> c) { serve(std::move(c)); });
    svr.new_task_queue = [] { return new InlineQueue; };
    svr.onAccepted = [this](int sock) { front->admit(sock); };
    // Content-Length bodies past the cap are refused by httplib itself too (precheck answers first, with
    // each route's own limit: the blob limit for uploads, --max-body for the rest).
    svr.set_payload_max_length(static_cast<std::size_t>(routes.largestBody()));
    metrics.setCollector([this](std::ostream& o) { stats.render(o); });

    svr.set_pre_routing_handler([this](const httplib::Request& req, httplib::Response& res) {
      // A request the 100-continue handler let through has spent its rate-limit token already.
      if (auto early = earlyAnswer(req, /*limit=*/!tContinued)) {
        apply(std::move(*early), res);
        return httplib::Server::HandlerResponse::Handled;
      }
      return httplib::Server::HandlerResponse::Unhandled;
    });
    // `Expect: 100-continue` (curl sends it for bodies over 1 MiB): the header checks first, so a refused
    // upload (401, 411, 413, 507, ...) is answered before the client sends a byte of it.
    svr.set_expect_100_continue_handler([this](const httplib::Request& req, httplib::Response& res) {
      if (auto early = earlyAnswer(req, /*limit=*/true)) {
        apply(std::move(*early), res);
        return res.status;
      }
      tContinued = true;
      return 100;
    });

    auto plain = [this](const httplib::Request& req, httplib::Response& res) {
      apply(routes.handle(convert(req)), res);
    };
    svr.Get(".*", plain);
    svr.Delete(".*", plain);
    svr.Options(".*", plain);
    svr.Put(".*", plain);
    svr.Patch(".*", plain);
    // POST and PUT bodies are read through a ContentReader: so the cap holds for chunked bodies as well,
    // and so that a route that streams its body gets it piece by piece (never whole in memory).
    const auto withBody = [this](const httplib::Request& req, httplib::Response& res,
                                 const httplib::ContentReader& reader) {
      HttpRequest r = convert(req);
      if (routes.streamsBody(r)) {
        r.read_body = [&reader](const BodySink& sink) {
          return reader([&sink](const char* data, std::size_t len) { return sink(data, len); });
        };
        apply(routes.handle(r), res);
        return;
      }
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
    };
    svr.Post(".*", withBody);
    svr.Put(".*", withBody);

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
      tAnswerCloses = res.get_header_value("Connection") == "close";
      metrics.countRequest(res.status);
      double ms = std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - tRequestStart).count();
      // The path only (no query: it may carry an access token), escaped by the JSON encoder.
      log.log(res.status >= 500 ? LogLevel::Warn : LogLevel::Info, "request",
              {{"method", req.method}, {"path", req.path}, {"remote", req.remote_addr}},
              {{"status", res.status}, {"ms", ms}});
    });
  }

  ~Impl() {
    shutdownWorkers();
    metrics.setCollector(nullptr);
    ::close(stopFd);
  }

  void shutdownWorkers() {
    stopping = true;
    std::uint64_t one = 1;
    (void)!::write(stopFd, &one, sizeof one);
    front->stop();
    workers->shutdown();
  }

  // One request of a connection on a worker thread; then back to the front (keep-alive) or closed.
  void serve(std::unique_ptr<Connection> conn) {
    tRequestStart = Clock::now();
    tAnswerCloses = false;
    tContinued = false;
    const BodyFraming framing = bodyFraming(std::string_view(conn->buffer).substr(0, conn->headerEnd));
    const bool last = stopping || conn->requests + 1 >= static_cast<std::size_t>(options.keep_alive_max);
    ConnectionStream strm(*conn, stopFd, options.read_timeout, options.write_timeout, options.body_timeout,
                          options.min_body_rate, stats);
    bool closedByClient = false;
    const bool ok = svr.serveOne(strm, last, closedByClient);
    ++conn->requests;
    // Keep the connection only if the request was read to its end: an early answer (413, 401, 429)
    // leaves a body that 0.11.4 would otherwise parse as the next request.
    const bool bodyRead = !framing.chunked && !framing.unknown && strm.consumed() >= conn->headerEnd + framing.length;
    // (A chunked body's end is not known here: such a connection just closes, as before.)
    const bool unread = !framing.chunked && !framing.unknown && !bodyRead;
    if (unread && !strm.failed() && !stopping) linger(conn->fd());
    if (!ok || last || closedByClient || tAnswerCloses || strm.failed() || !bodyRead || stopping) return;
    strm.keepUnread();
    front->resume(std::move(conn));
  }

  // What is answered from the request header alone: the route's prechecks (auth, limits, a blob
  // upload's digest, length and quota), a body type no route reads, the rate limit.
  std::optional<HttpResponse> earlyAnswer(const httplib::Request& req, bool limit) {
    HttpRequest r = convert(req);
    std::optional<HttpResponse> early = routes.precheck(r);
    if (!early && req.is_multipart_form_data()) {
      // httplib would parse it as form parts for a reader no route gives.
      early = Routes::error(ApiError(415, "unsupported_media_type", "multipart/form-data bodies are not accepted"));
      early->close = true;
    }
    if (!early && limit) early = rateLimit(r, req.remote_addr);
    if (!early) return std::nullopt;
    for (auto& h : routes.corsHeaders(r)) early->headers.push_back(std::move(h));
    return early;
  }

  // An answer sent before the body was read (413, 507, 401, ...): close our side, then read and drop
  // what the client still sends for a moment, so that its unread bytes do not make our close a reset
  // that discards the answer before the client reads it (a client without Expect: 100-continue sends
  // the body regardless). Bounded in time and bytes: a refused upload costs at most this.
  void linger(int fd) {
    ::shutdown(fd, SHUT_WR);
    const auto deadline = Clock::now() + std::chrono::milliseconds(1000);
    char sink[65536];
    std::size_t drained = 0;
    while (drained < (16u << 20)) {
      const auto left = std::chrono::duration_cast<std::chrono::milliseconds>(deadline - Clock::now()).count();
      if (left <= 0) break;
      pollfd fds[2] = {{fd, POLLIN, 0}, {stopFd, POLLIN, 0}};
      const int n = ::poll(fds, 2, static_cast<int>(left));
      if (n < 0 && errno == EINTR) continue;
      if (n <= 0 || (fds[1].revents & POLLIN)) break;
      const ssize_t got = ::recv(fd, sink, sizeof sink, MSG_DONTWAIT);
      if (got < 0 && (errno == EAGAIN || errno == EINTR)) continue;
      if (got <= 0) break;  // the client closed: its answer was read
      drained += static_cast<std::size_t>(got);
    }
  }

  // Token bucket on submissions (429 + Retry-After), after the cheaper prechecks.
  std::optional<HttpResponse> rateLimit(const HttpRequest& r, const std::string& remote) {
    if (!limiter.enabled() || r.method != "POST" || (r.path != "/v1/jobs" && r.path != "/v1/validate"))
      return std::nullopt;
    std::string key = "addr:" + remote;
    if (options.rate_limit_by_token) {  // precheck has verified the token by now
      const std::string auth = r.header("authorization");
      key = "token:" + (auth.rfind("Bearer ", 0) == 0 ? auth.substr(7) : r.param("access_token"));
    }
    const int wait = limiter.acquire(key);
    if (wait == 0) return std::nullopt;
    stats.rate_limited.fetch_add(1);
    HttpResponse e = Routes::error(
        ApiError(429, "rate_limited", "too many submissions; retry in " + std::to_string(wait) + " s").withRetryAfter(wait));
    e.close = true;  // the body stays unread
    return e;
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
    } else if (r.file) {
      sendFile(std::move(r.file), r.content_type, res);
    } else if (r.shared_body) {
      // Straight from the shared bytes (httplib asks for [offset, offset + length) of the whole body or
      // of each requested range).
      auto bytes = std::move(r.shared_body);
      const std::size_t size = bytes->size();
      res.set_content_provider(size, r.content_type,
                               [this, bytes](std::size_t offset, std::size_t length, httplib::DataSink& sink) {
                                 if (stopping) return false;
                                 return sink.write(bytes->data() + offset, std::min(length, bytes->size() - offset));
                               });
    } else if (!r.body.empty() || !r.content_type.empty()) {
      res.set_content(std::move(r.body), r.content_type.c_str());
    }
  }

  // The file with its Content-Length, one piece at a time through one buffer (allocated at the first
  // piece: an answer that sends no body reads nothing). httplib asks for [offset, offset + length) of the
  // whole file or of each requested range. A short read (the file truncated in place since it was
  // opened: our own writes rename, so only an outside hand does that) ends the response early; the
  // client sees fewer bytes than the Content-Length promised and the connection closes.
  void sendFile(std::shared_ptr<const StoredFile> file, const std::string& contentType, httplib::Response& res) {
    const std::uint64_t size = file->size();
    auto buffer = std::make_shared<std::vector<char>>();
    const std::size_t piece = std::max<std::size_t>(1, options.file_piece);
    res.set_content_provider(
        static_cast<std::size_t>(size), contentType,
        [this, file, buffer, piece](std::size_t offset, std::size_t length, httplib::DataSink& sink) {
          if (stopping) return false;
          const std::size_t want = std::min(length, piece);
          if (buffer->size() < want) buffer->resize(want);
          const std::size_t got = file->read(offset, buffer->data(), want);
          if (got != want) {
            log.log(LogLevel::Warn, "file_short_read", {},
                    {{"offset", static_cast<double>(offset)}, {"asked", static_cast<double>(want)},
                     {"read", static_cast<double>(got)}});
            return false;
          }
          return sink.write(buffer->data(), got);
        });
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

void HttpServer::run() {
  impl_->front->start();
  // httplib's accept loop: on EMFILE it sleeps 1 ms and accepts again, so it survives a full file table;
  // the connection caps (clamped below RLIMIT_NOFILE) keep it from getting there.
  impl_->svr.listen_after_bind();
  impl_->shutdownWorkers();
}

void HttpServer::stop() {
  impl_->stopping = true;
  impl_->svr.stop();
}

const ConnectionStats& HttpServer::connectionStats() const { return impl_->stats; }

}  // namespace lucent::server
