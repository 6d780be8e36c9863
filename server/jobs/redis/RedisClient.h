#pragma once
// A small synchronous Redis client over hiredis (issue 9). One RedisClient is one connection and is NOT
// thread-safe: every thread that talks to Redis owns its own client (or leases one from a RedisPool).
//
// Failure model, chosen so that callers can reason about exactly-once effects:
//   * An error reply from the server (WRONGTYPE, a Lua error, ...) is thrown as RedisError; the
//     connection stays usable.
//   * Any I/O failure (refused, reset, timeout) drops the connection and throws RedisUnavailable. A
//     command that failed mid-flight is NEVER resent by the client: it may or may not have executed, and
//     only the caller knows whether it is idempotent.
//   * The next command reconnects, but no sooner than the current backoff delay (exponential from
//     backoff_min to backoff_max, reset by a successful connect). Until then commands fail fast with
//     RedisUnavailable, so an API thread answers 503 at once instead of hammering a dead server.
//   * waitConnected() blocks (with the same backoff) until a connection is up: worker loops use it.
#include <chrono>
#include <condition_variable>
#include <cstdint>
#include <initializer_list>
#include <map>
#include <memory>
#include <mutex>
#include <stdexcept>
#include <string>
#include <string_view>
#include <vector>

struct redisContext;

namespace lucent::redis {

// redis://HOST:PORT (PORT defaults to 6379). Throws std::invalid_argument with the reason.
struct Endpoint {
  std::string host = "127.0.0.1";
  int port = 6379;
  static Endpoint parse(std::string_view url);
  std::string url() const { return "redis://" + host + ":" + std::to_string(port); }
};

// An error reply (the server understood the command and refused it).
class RedisError : public std::runtime_error {
public:
  using std::runtime_error::runtime_error;
};

// The server cannot be reached (or the connection broke during a command).
class RedisUnavailable : public std::runtime_error {
public:
  using std::runtime_error::runtime_error;
};

// A typed, owning copy of a hiredis reply.
struct Reply {
  enum class Type { Nil, Status, Error, Integer, String, Array };
  Type type = Type::Nil;
  long long integer = 0;
  std::string str;  // Status, Error, String
  std::vector<Reply> elements;

  bool isNil() const { return type == Type::Nil; }
  bool isArray() const { return type == Type::Array; }
  bool isString() const { return type == Type::String || type == Type::Status; }
  // Accessors that throw RedisError when the reply is not of the expected type (a protocol surprise
  // is a bug or a version mismatch, never silently a default value).
  const std::string& asString() const;
  long long asInteger() const;  // Integer, or a String holding an integer (Lua tonumber results)
  const std::vector<Reply>& asArray() const;
  std::size_t size() const { return elements.size(); }
  const Reply& operator[](std::size_t i) const;
  // Flat [k1, v1, k2, v2, ...] arrays (HGETALL, stream entry fields) as a map; nil -> empty.
  std::map<std::string, std::string> asMap() const;
};

struct ClientOptions {
  Endpoint endpoint;
  std::chrono::milliseconds connect_timeout{1000};
  std::chrono::milliseconds command_timeout{5000};
  std::chrono::milliseconds backoff_min{50};
  std::chrono::milliseconds backoff_max{2000};
};

using Args = std::vector<std::string>;

class RedisClient {
public:
  explicit RedisClient(ClientOptions options);
  ~RedisClient();
  RedisClient(const RedisClient&) = delete;
  RedisClient& operator=(const RedisClient&) = delete;

  // One command; error replies throw RedisError.
  Reply command(const Args& args);
  Reply command(std::initializer_list<std::string_view> args);
  // A command whose reply may take `timeout` longer than usual (XREADGROUP BLOCK, XREAD BLOCK).
  Reply blockingCommand(const Args& args, std::chrono::milliseconds extra);

  // Sends every command, then reads every reply (one round trip). Error replies are returned as
  // Reply::Type::Error elements rather than thrown, so one refused command does not hide the others.
  std::vector<Reply> pipeline(const std::vector<Args>& commands);

  // EVALSHA with the script's SHA1, loading it (SCRIPT LOAD) on first use and again after NOSCRIPT
  // (a restarted Redis has an empty script cache).
  Reply eval(const std::string& script, const Args& keys, const Args& argv);

  bool connected() const { return ctx_ != nullptr; }
  // Connects now if needed, waiting with backoff until `deadline`; false if still down then.
  bool waitConnected(std::chrono::steady_clock::time_point deadline);
  void disconnect();
  const ClientOptions& options() const { return options_; }
  // Number of successful connects (1 for the first), for tests and metrics.
  std::uint64_t connects() const { return connects_; }

private:
  void ensureConnected();   // throws RedisUnavailable (fast while backing off)
  bool tryConnect();        // one attempt; updates the backoff state
  Reply roundTrip(const Args& args, std::chrono::milliseconds timeout);
  [[noreturn]] void fail(const std::string& what);

  ClientOptions options_;
  redisContext* ctx_ = nullptr;
  std::chrono::milliseconds backoff_{0};
  std::chrono::steady_clock::time_point next_attempt_{};
  std::string last_error_;
  std::uint64_t connects_ = 0;
  std::map<std::string, std::string> script_sha_;  // script text -> SHA1 loaded on this server
};

// A bounded pool of clients for threads that come and go (HTTP handlers). lease() blocks while all
// clients are in use, up to the command timeout, then throws RedisUnavailable.
class RedisPool {
public:
  RedisPool(ClientOptions options, std::size_t size);
  ~RedisPool();

  class Lease {
  public:
    Lease(RedisPool* pool, std::unique_ptr<RedisClient> client) : pool_(pool), client_(std::move(client)) {}
    Lease(Lease&&) = default;
    Lease& operator=(Lease&&) = delete;
    ~Lease();
    RedisClient* operator->() { return client_.get(); }
    RedisClient& operator*() { return *client_; }

  private:
    RedisPool* pool_;
    std::unique_ptr<RedisClient> client_;
  };

  Lease lease();
  const ClientOptions& options() const { return options_; }

private:
  void giveBack(std::unique_ptr<RedisClient> client);

  ClientOptions options_;
  std::size_t size_;
  std::size_t created_ = 0;
  std::mutex mutex_;
  std::condition_variable cv_;
  std::vector<std::unique_ptr<RedisClient>> idle_;
};

}  // namespace lucent::redis
