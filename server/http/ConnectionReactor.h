#pragma once
// The connection front of lucentd (no httplib here). cpp-httplib 0.11.4 gives every accepted socket a
// thread that blocks until the request arrives, so N idle or slowloris connections take N threads. Here
// one epoll thread owns every connection until it has sent a complete request header (request line and
// headers, up to the blank line); only then is it handed to an HTTP worker, which runs httplib's
// request processing on the bytes already read. Idle and half-sent connections cost a few hundred bytes
// and no thread, and are closed at fixed deadlines:
//   - a new connection must deliver its whole header within `header_timeout` of being accepted;
//   - a kept-alive connection may stay silent for `keep_alive_timeout` after an answer, then has
//     `header_timeout` from its first byte;
//   - a header over `max_header_bytes` is answered 431, a timed-out partial header 408, then closed.
// Admission (called on httplib's accept thread) refuses a connection past `max_per_address` from its
// peer address or past `max_connections` in all, before any thread or buffer is spent on it.
#include <atomic>
#include <chrono>
#include <cstddef>
#include <functional>
#include <memory>
#include <mutex>
#include <ostream>
#include <string>
#include <thread>
#include <unordered_map>
#include <vector>

namespace lucent::server {

struct ConnectionLimits {
  std::size_t max_connections = 4096;  // all peers together; clamped below RLIMIT_NOFILE at start
  std::size_t max_per_address = 128;   // per peer address
  std::chrono::milliseconds header_timeout{10000};
  std::chrono::milliseconds keep_alive_timeout{5000};
  std::size_t max_header_bytes = 32 * 1024;  // request line + headers (nginx's default is 4 x 8 KiB too)
};

// Counters for /metrics (Prometheus text), updated from every connection-layer thread.
struct ConnectionStats {
  std::atomic<long> open{0};            // connections held (waiting for a header or being answered)
  std::atomic<long> waiting{0};         // of which waiting in the epoll front (idle or partial header)
  std::atomic<std::uint64_t> accepted{0};
  std::atomic<std::uint64_t> refused_per_address{0};
  std::atomic<std::uint64_t> refused_total{0};
  std::atomic<std::uint64_t> refused_busy{0};     // complete header, but every worker and queue slot taken
  std::atomic<std::uint64_t> timeout_idle{0};     // no byte of a request before the deadline
  std::atomic<std::uint64_t> timeout_header{0};   // part of a header before the deadline (408)
  std::atomic<std::uint64_t> timeout_body{0};     // a body read that waited past the read timeout
  std::atomic<std::uint64_t> timeout_write{0};    // a response write that waited past the write timeout
  std::atomic<std::uint64_t> header_too_large{0}; // 431 from the front
  std::atomic<std::uint64_t> rate_limited{0};     // 429 answers
  void render(std::ostream& o) const;
};

class AddressTable;

// One client connection. Destroying it (on whichever thread) closes the socket and frees its slot in
// the per-address table.
class Connection {
public:
  Connection(int fd, std::string peer, int peerPort, std::shared_ptr<AddressTable> table, ConnectionStats& stats);
  ~Connection();
  Connection(const Connection&) = delete;
  Connection& operator=(const Connection&) = delete;

  int fd() const { return fd_; }
  const std::string& peer() const { return peer_; }
  int peerPort() const { return peerPort_; }

  // Received bytes not yet consumed: a header, the start of its body, pipelined requests.
  std::string buffer;
  std::size_t requests = 0;    // answered on this connection
  std::size_t headerEnd = 0;   // set at dispatch: bytes of buffer up to and including the blank line

  // Front state.
  std::chrono::steady_clock::time_point deadline;
  bool headerClock = false;    // the header deadline is running (false: keep-alive idle)
  std::size_t scanned = 0;     // buffer bytes already searched for the blank line

private:
  int fd_;
  std::string peer_;
  int peerPort_;
  std::shared_ptr<AddressTable> table_;
  ConnectionStats& stats_;
};

// The first complete request header in `buf`: the offset just past its blank line, or 0 when incomplete.
// `from` is where a previous search stopped (the search resumes 3 bytes before it).
std::size_t findHeaderEnd(const std::string& buf, std::size_t from);

class ConnectionReactor {
public:
  // Called on the reactor thread with a connection whose header is complete. Returns false (leaving
  // `conn` untouched) when no worker can take it: the front then answers 503 and closes it.
  using Dispatch = std::function<bool(std::unique_ptr<Connection>& conn)>;

  ConnectionReactor(ConnectionLimits limits, ConnectionStats& stats, Dispatch dispatch);
  ~ConnectionReactor();
  ConnectionReactor(const ConnectionReactor&) = delete;
  ConnectionReactor& operator=(const ConnectionReactor&) = delete;

  // Takes ownership of an accepted socket (any thread; never blocks). False: refused and closed.
  bool admit(int fd);
  // A worker hands back a kept-alive connection (unconsumed bytes stay in its buffer).
  void resume(std::unique_ptr<Connection> conn);

  void start();
  void stop();  // closes every waiting connection; joins the thread

  const ConnectionLimits& limits() const { return limits_; }

private:
  void loop();
  void drainInbox();
  enum class Fate { Wait, Dispatch, TooLarge, Close };
  void add(std::unique_ptr<Connection> conn);
  std::unique_ptr<Connection> take(int fd);  // out of the epoll set and the table
  void onReadable(int fd);
  Fate decide(Connection& conn, bool eof) const;
  void act(std::unique_ptr<Connection>& conn, Fate fate);
  void sweep(std::chrono::steady_clock::time_point now);
  void wake();

  ConnectionLimits limits_;
  ConnectionStats& stats_;
  Dispatch dispatch_;
  std::shared_ptr<AddressTable> table_;
  std::string tooLarge_;  // the canned 431
  int epoll_ = -1;
  int wake_ = -1;  // eventfd: new and resumed connections in the inbox, or stop
  std::mutex inboxMutex_;
  std::vector<std::unique_ptr<Connection>> inbox_;
  std::unordered_map<int, std::unique_ptr<Connection>> waiting_;
  std::atomic<bool> stop_{false};
  std::thread thread_;
};

// Raises RLIMIT_NOFILE's soft limit to its hard limit; returns the soft limit now in force.
long raiseFileLimit();

// The numeric address and port of a socket's peer (`peer`) or its own end; false (unchanged) on failure.
bool socketAddress(int fd, bool peer, std::string& ip, int& port);

// Canned answers the front writes itself (a complete HTTP/1.1 response with the JSON error envelope).
std::string cannedResponse(int status, const char* reason, const char* code, const char* message, int retryAfter = 0);

}  // namespace lucent::server
