#include "server/http/ConnectionReactor.h"

#include <arpa/inet.h>
#include <fcntl.h>
#include <netinet/in.h>
#include <netinet/tcp.h>
#include <sys/epoll.h>
#include <sys/eventfd.h>
#include <sys/resource.h>
#include <sys/socket.h>
#include <unistd.h>

#include <cerrno>
#include <cstring>

#include "server/api/Api.h"

namespace lucent::server {

// Open connections per peer address plus the total, shared by the accept thread (acquire) and whoever
// destroys a Connection (release).
class AddressTable {
public:
  enum class Verdict { Ok, PerAddress, Total };
  Verdict acquire(const std::string& peer, const ConnectionLimits& limits) {
    std::lock_guard lock(mutex_);
    if (total_ >= limits.max_connections) return Verdict::Total;
    std::size_t& n = counts_[peer];
    if (n >= limits.max_per_address) return Verdict::PerAddress;
    ++n;
    ++total_;
    return Verdict::Ok;
  }
  void release(const std::string& peer) {
    std::lock_guard lock(mutex_);
    auto it = counts_.find(peer);
    if (it == counts_.end()) return;
    --total_;
    if (--it->second == 0) counts_.erase(it);  // the table holds only addresses with open connections
  }

private:
  std::mutex mutex_;
  std::unordered_map<std::string, std::size_t> counts_;
  std::size_t total_ = 0;
};

namespace {

using Clock = std::chrono::steady_clock;

void sendCanned(int fd, const std::string& response) {
  // Best effort and never blocking: a few hundred bytes always fit an empty socket buffer.
  (void)::send(fd, response.data(), response.size(), MSG_NOSIGNAL | MSG_DONTWAIT);
  ::shutdown(fd, SHUT_WR);
}

const std::string& refusedPerAddress() {
  static const std::string r = cannedResponse(503, "Service Unavailable", "too_many_connections",
                                              "too many open connections from this address", 1);
  return r;
}
const std::string& refusedTotal() {
  static const std::string r =
      cannedResponse(503, "Service Unavailable", "too_many_connections", "too many open connections", 1);
  return r;
}

}  // namespace

bool socketAddress(int fd, bool peer, std::string& ip, int& port) {
  sockaddr_storage addr{};
  socklen_t len = sizeof addr;
  char text[INET6_ADDRSTRLEN] = "";
  auto* sa = reinterpret_cast<sockaddr*>(&addr);
  if ((peer ? ::getpeername(fd, sa, &len) : ::getsockname(fd, sa, &len)) != 0) return false;
  if (addr.ss_family == AF_INET) {
    auto* a = reinterpret_cast<sockaddr_in*>(&addr);
    ::inet_ntop(AF_INET, &a->sin_addr, text, sizeof text);
    port = ntohs(a->sin_port);
  } else if (addr.ss_family == AF_INET6) {
    auto* a = reinterpret_cast<sockaddr_in6*>(&addr);
    ::inet_ntop(AF_INET6, &a->sin6_addr, text, sizeof text);
    port = ntohs(a->sin6_port);
  } else {
    return false;
  }
  ip = text;
  return true;
}

std::string cannedResponse(int status, const char* reason, const char* code, const char* message, int retryAfter) {
  std::string body = errorEnvelope(code, message);
  std::string r = "HTTP/1.1 " + std::to_string(status) + " " + reason + "\r\n";
  r += "Content-Type: application/json\r\nConnection: close\r\nContent-Length: " + std::to_string(body.size()) +
       "\r\n";
  if (retryAfter > 0) r += "Retry-After: " + std::to_string(retryAfter) + "\r\n";
  r += "\r\n" + body;
  return r;
}

void ConnectionStats::render(std::ostream& o) const {
  o << "# HELP lucent_http_connections Open HTTP connections (state: waiting = idle or partial header in the "
       "front, active = on an HTTP worker).\n# TYPE lucent_http_connections gauge\n";
  const long w = waiting.load(), all = open.load();
  o << "lucent_http_connections{state=\"waiting\"} " << w << "\n"
    << "lucent_http_connections{state=\"active\"} " << std::max(0L, all - w) << "\n";
  o << "# HELP lucent_http_connections_accepted_total Connections admitted.\n"
       "# TYPE lucent_http_connections_accepted_total counter\n"
    << "lucent_http_connections_accepted_total " << accepted.load() << "\n";
  o << "# HELP lucent_http_connections_refused_total Connections refused at accept (per_address and total: "
       "the caps; busy: no HTTP worker free).\n# TYPE lucent_http_connections_refused_total counter\n"
    << "lucent_http_connections_refused_total{reason=\"per_address\"} " << refused_per_address.load() << "\n"
    << "lucent_http_connections_refused_total{reason=\"total\"} " << refused_total.load() << "\n"
    << "lucent_http_connections_refused_total{reason=\"busy\"} " << refused_busy.load() << "\n";
  o << "# HELP lucent_http_timeouts_total Connections closed on a timeout, by phase.\n"
       "# TYPE lucent_http_timeouts_total counter\n"
    << "lucent_http_timeouts_total{phase=\"idle\"} " << timeout_idle.load() << "\n"
    << "lucent_http_timeouts_total{phase=\"header\"} " << timeout_header.load() << "\n"
    << "lucent_http_timeouts_total{phase=\"body\"} " << timeout_body.load() << "\n"
    << "lucent_http_timeouts_total{phase=\"write\"} " << timeout_write.load() << "\n";
  o << "# HELP lucent_http_header_too_large_total Requests whose header exceeded the front's limit (431).\n"
       "# TYPE lucent_http_header_too_large_total counter\n"
    << "lucent_http_header_too_large_total " << header_too_large.load() << "\n";
  o << "# HELP lucent_http_rate_limited_total Submissions refused by the rate limit (429).\n"
       "# TYPE lucent_http_rate_limited_total counter\n"
    << "lucent_http_rate_limited_total " << rate_limited.load() << "\n";
}

Connection::Connection(int fd, std::string peer, int peerPort, std::shared_ptr<AddressTable> table,
                       ConnectionStats& stats)
    : fd_(fd), peer_(std::move(peer)), peerPort_(peerPort), table_(std::move(table)), stats_(stats) {
  stats_.open.fetch_add(1);
}

Connection::~Connection() {
  ::close(fd_);
  table_->release(peer_);
  stats_.open.fetch_sub(1);
}

std::size_t findHeaderEnd(const std::string& buf, std::size_t from) {
  // httplib ends a header at a line that is exactly CRLF. A request starting with CRLF is complete too:
  // httplib answers it 400 at once.
  if (buf.size() >= 2 && buf[0] == '\r' && buf[1] == '\n') return 2;
  std::size_t start = from > 3 ? from - 3 : 0;
  std::size_t at = buf.find("\n\r\n", start);
  return at == std::string::npos ? 0 : at + 3;
}

ConnectionReactor::ConnectionReactor(ConnectionLimits limits, ConnectionStats& stats, Dispatch dispatch)
    : limits_(limits),
      stats_(stats),
      dispatch_(std::move(dispatch)),
      table_(std::make_shared<AddressTable>()),
      tooLarge_(cannedResponse(431, "Request Header Fields Too Large", "headers_too_large",
                               ("request line and headers exceed " + std::to_string(limits.max_header_bytes) +
                                " bytes").c_str())) {
  epoll_ = ::epoll_create1(EPOLL_CLOEXEC);
  wake_ = ::eventfd(0, EFD_NONBLOCK | EFD_CLOEXEC);
  if (epoll_ < 0 || wake_ < 0) throw std::runtime_error(std::string("epoll/eventfd: ") + std::strerror(errno));
  epoll_event ev{};
  ev.events = EPOLLIN;
  ev.data.fd = wake_;
  ::epoll_ctl(epoll_, EPOLL_CTL_ADD, wake_, &ev);
}

ConnectionReactor::~ConnectionReactor() {
  stop();
  ::close(wake_);
  ::close(epoll_);
}

void ConnectionReactor::start() { thread_ = std::thread([this] { loop(); }); }

void ConnectionReactor::stop() {
  stop_ = true;
  wake();
  if (thread_.joinable()) thread_.join();
  std::lock_guard lock(inboxMutex_);
  inbox_.clear();
  waiting_.clear();
}

void ConnectionReactor::wake() {
  std::uint64_t one = 1;
  (void)!::write(wake_, &one, sizeof one);
}

bool ConnectionReactor::admit(int fd) {
  std::string peer = "?";
  int port = 0;
  socketAddress(fd, true, peer, port);
  switch (table_->acquire(peer, limits_)) {
    case AddressTable::Verdict::PerAddress:
      stats_.refused_per_address.fetch_add(1);
      sendCanned(fd, refusedPerAddress());
      ::close(fd);
      return false;
    case AddressTable::Verdict::Total:
      stats_.refused_total.fetch_add(1);
      sendCanned(fd, refusedTotal());
      ::close(fd);
      return false;
    case AddressTable::Verdict::Ok: break;
  }
  // From here the Connection owns the socket and the slot.
  auto conn = std::make_unique<Connection>(fd, std::move(peer), port, table_, stats_);
  stats_.accepted.fetch_add(1);
  int flags = ::fcntl(fd, F_GETFL, 0);
  ::fcntl(fd, F_SETFL, flags | O_NONBLOCK);
  int one = 1;
  // Answers are written as a header and a body: without NODELAY, Nagle holds the body for the peer's
  // delayed ACK (40 ms).
  ::setsockopt(fd, IPPROTO_TCP, TCP_NODELAY, &one, sizeof one);
  conn->deadline = Clock::now() + limits_.header_timeout;
  conn->headerClock = true;
  {
    std::lock_guard lock(inboxMutex_);
    if (stop_) return false;  // conn closes here
    inbox_.push_back(std::move(conn));
  }
  wake();
  return true;
}

void ConnectionReactor::resume(std::unique_ptr<Connection> conn) {
  const auto now = Clock::now();
  conn->scanned = 0;
  conn->headerEnd = 0;
  conn->headerClock = !conn->buffer.empty();
  conn->deadline = now + (conn->headerClock ? limits_.header_timeout : limits_.keep_alive_timeout);
  {
    std::lock_guard lock(inboxMutex_);
    if (stop_) return;
    inbox_.push_back(std::move(conn));
  }
  wake();
}

void ConnectionReactor::drainInbox() {
  std::vector<std::unique_ptr<Connection>> batch;
  {
    std::lock_guard lock(inboxMutex_);
    batch.swap(inbox_);
  }
  for (auto& c : batch) add(std::move(c));
}

void ConnectionReactor::add(std::unique_ptr<Connection> conn) {
  if (!conn->buffer.empty()) {  // a pipelined request may already be complete
    Fate f = decide(*conn, false);
    if (f != Fate::Wait) return act(conn, f);
  }
  epoll_event ev{};
  ev.events = EPOLLIN | EPOLLRDHUP;
  ev.data.fd = conn->fd();
  if (::epoll_ctl(epoll_, EPOLL_CTL_ADD, conn->fd(), &ev) != 0) return;  // conn closes
  stats_.waiting.fetch_add(1);
  waiting_.emplace(conn->fd(), std::move(conn));
}

std::unique_ptr<Connection> ConnectionReactor::take(int fd) {
  auto it = waiting_.find(fd);
  if (it == waiting_.end()) return nullptr;
  // Out of the epoll set before the socket moves on (or is closed and its number reused).
  ::epoll_ctl(epoll_, EPOLL_CTL_DEL, fd, nullptr);
  std::unique_ptr<Connection> conn = std::move(it->second);
  waiting_.erase(it);
  stats_.waiting.fetch_sub(1);
  return conn;
}

void ConnectionReactor::onReadable(int fd) {
  auto it = waiting_.find(fd);
  if (it == waiting_.end()) return;
  Connection& conn = *it->second;
  bool eof = false;
  char chunk[16384];
  for (;;) {
    ssize_t n = ::recv(fd, chunk, sizeof chunk, 0);
    if (n > 0) {
      if (!conn.headerClock) {  // first byte after a keep-alive pause: the header clock starts now
        conn.headerClock = true;
        conn.deadline = Clock::now() + limits_.header_timeout;
      }
      conn.buffer.append(chunk, static_cast<std::size_t>(n));
      if (conn.buffer.size() > limits_.max_header_bytes) break;  // decide(): complete or 431
      continue;
    }
    if (n == 0) eof = true;
    else if (errno == EINTR) continue;
    else if (errno != EAGAIN && errno != EWOULDBLOCK) eof = true;
    break;
  }
  Fate f = decide(conn, eof);
  if (f == Fate::Wait) return;
  auto owned = take(fd);
  act(owned, f);
}

ConnectionReactor::Fate ConnectionReactor::decide(Connection& conn, bool eof) const {
  const std::size_t end = findHeaderEnd(conn.buffer, conn.scanned);
  conn.scanned = conn.buffer.size();
  if (end > 0 && end <= limits_.max_header_bytes) {
    conn.headerEnd = end;
    return Fate::Dispatch;
  }
  if (end > 0 || conn.buffer.size() > limits_.max_header_bytes) return Fate::TooLarge;
  // The peer closed (or failed) before sending a whole header: nothing to answer.
  return eof ? Fate::Close : Fate::Wait;
}

void ConnectionReactor::act(std::unique_ptr<Connection>& conn, Fate fate) {
  if (!conn) return;
  if (fate == Fate::Dispatch) {
    if (dispatch_(conn)) return;  // moved to a worker
    stats_.refused_busy.fetch_add(1);
    static const std::string busy = cannedResponse(503, "Service Unavailable", "busy", "every HTTP worker is busy", 1);
    sendCanned(conn->fd(), busy);
  } else if (fate == Fate::TooLarge) {
    stats_.header_too_large.fetch_add(1);
    sendCanned(conn->fd(), tooLarge_);
  }
  conn.reset();
}

void ConnectionReactor::sweep(Clock::time_point now) {
  static const std::string timedOut =
      cannedResponse(408, "Request Timeout", "timeout", "the request header did not arrive in time");
  std::vector<std::pair<int, bool>> expired;  // fd, had a partial header
  for (const auto& [fd, conn] : waiting_)
    if (now >= conn->deadline) expired.emplace_back(fd, !conn->buffer.empty());
  for (auto [fd, partial] : expired) {
    (partial ? stats_.timeout_header : stats_.timeout_idle).fetch_add(1);
    auto conn = take(fd);
    if (conn && partial) sendCanned(conn->fd(), timedOut);
  }
}

void ConnectionReactor::loop() {
  // Deadlines are checked by a sweep every 100 ms: O(waiting connections), at most max_connections, so a
  // deadline is late by at most the sweep period.
  constexpr auto kSweep = std::chrono::milliseconds(100);
  auto nextSweep = Clock::now() + kSweep;
  std::vector<epoll_event> events(512);
  while (!stop_) {
    int n = ::epoll_wait(epoll_, events.data(), static_cast<int>(events.size()),
                         static_cast<int>(kSweep.count()));
    if (n < 0 && errno != EINTR) break;
    for (int i = 0; i < n; ++i) {
      const int fd = events[i].data.fd;
      if (fd == wake_) {
        std::uint64_t count;
        (void)!::read(wake_, &count, sizeof count);
        continue;
      }
      onReadable(fd);
    }
    drainInbox();
    const auto now = Clock::now();
    if (now >= nextSweep) {
      sweep(now);
      nextSweep = now + kSweep;
    }
  }
}

long raiseFileLimit() {
  rlimit rl{};
  if (::getrlimit(RLIMIT_NOFILE, &rl) != 0) return 1024;
  if (rl.rlim_cur < rl.rlim_max) {
    rlimit want = rl;
    want.rlim_cur = rl.rlim_max;
    if (::setrlimit(RLIMIT_NOFILE, &want) == 0) rl = want;
  }
  return rl.rlim_cur == RLIM_INFINITY ? (1L << 20) : static_cast<long>(rl.rlim_cur);
}

}  // namespace lucent::server
