#include "server/jobs/redis/RedisClient.h"

#include <hiredis/hiredis.h>

#include <poll.h>
#include <sys/socket.h>

#include <algorithm>
#include <charconv>
#include <thread>

namespace lucent::redis {

namespace {

timeval toTimeval(std::chrono::milliseconds ms) {
  timeval tv{};
  tv.tv_sec = static_cast<time_t>(ms.count() / 1000);
  tv.tv_usec = static_cast<suseconds_t>((ms.count() % 1000) * 1000);
  return tv;
}

Reply convert(const redisReply* r) {
  Reply out;
  switch (r->type) {
    case REDIS_REPLY_NIL: out.type = Reply::Type::Nil; break;
    case REDIS_REPLY_STATUS:
      out.type = Reply::Type::Status;
      out.str.assign(r->str, r->len);
      break;
    case REDIS_REPLY_ERROR:
      out.type = Reply::Type::Error;
      out.str.assign(r->str, r->len);
      break;
    case REDIS_REPLY_INTEGER:
      out.type = Reply::Type::Integer;
      out.integer = r->integer;
      break;
    case REDIS_REPLY_STRING:
      out.type = Reply::Type::String;
      out.str.assign(r->str, r->len);
      break;
    case REDIS_REPLY_ARRAY:
      out.type = Reply::Type::Array;
      out.elements.reserve(r->elements);
      for (std::size_t i = 0; i < r->elements; ++i) out.elements.push_back(convert(r->element[i]));
      break;
    default:
      throw RedisError("redis: unknown reply type " + std::to_string(r->type));
  }
  return out;
}

struct ReplyDeleter {
  void operator()(void* r) const { freeReplyObject(r); }
};
using ReplyPtr = std::unique_ptr<void, ReplyDeleter>;

}  // namespace

Endpoint Endpoint::parse(std::string_view url) {
  constexpr std::string_view scheme = "redis://";
  if (url.substr(0, scheme.size()) != scheme)
    throw std::invalid_argument("queue URL must start with redis:// (got '" + std::string(url) + "')");
  std::string_view rest = url.substr(scheme.size());
  if (!rest.empty() && rest.back() == '/') rest.remove_suffix(1);
  if (rest.empty()) throw std::invalid_argument("queue URL has no host");
  Endpoint e;
  const auto colon = rest.rfind(':');
  if (colon == std::string_view::npos) {
    e.host = std::string(rest);
  } else {
    e.host = std::string(rest.substr(0, colon));
    const std::string_view port = rest.substr(colon + 1);
    int value = 0;
    const auto [ptr, ec] = std::from_chars(port.data(), port.data() + port.size(), value);
    if (ec != std::errc() || ptr != port.data() + port.size() || value < 1 || value > 65535)
      throw std::invalid_argument("queue URL has an invalid port '" + std::string(port) + "'");
    e.port = value;
  }
  if (e.host.empty()) throw std::invalid_argument("queue URL has no host");
  if (e.host.find_first_of("/@?#") != std::string::npos)
    throw std::invalid_argument("queue URL host '" + e.host + "' is not a plain host name");
  return e;
}

const std::string& Reply::asString() const {
  if (type != Type::String && type != Type::Status)
    throw RedisError("redis: expected a string reply, got type " + std::to_string(int(type)));
  return str;
}

long long Reply::asInteger() const {
  if (type == Type::Integer) return integer;
  if (type == Type::String) {
    long long v = 0;
    const auto [ptr, ec] = std::from_chars(str.data(), str.data() + str.size(), v);
    if (ec == std::errc() && ptr == str.data() + str.size()) return v;
  }
  throw RedisError("redis: expected an integer reply, got '" + str + "'");
}

const std::vector<Reply>& Reply::asArray() const {
  if (type != Type::Array) throw RedisError("redis: expected an array reply");
  return elements;
}

const Reply& Reply::operator[](std::size_t i) const {
  if (type != Type::Array || i >= elements.size()) throw RedisError("redis: reply index out of range");
  return elements[i];
}

std::map<std::string, std::string> Reply::asMap() const {
  std::map<std::string, std::string> m;
  if (type == Type::Nil) return m;
  const auto& a = asArray();
  for (std::size_t i = 0; i + 1 < a.size(); i += 2) {
    if (a[i + 1].isNil()) continue;
    m[a[i].asString()] = a[i + 1].type == Type::Integer ? std::to_string(a[i + 1].integer) : a[i + 1].asString();
  }
  return m;
}

RedisClient::RedisClient(ClientOptions options) : options_(std::move(options)) {}

RedisClient::~RedisClient() { disconnect(); }

void RedisClient::disconnect() {
  if (ctx_) {
    redisFree(ctx_);
    ctx_ = nullptr;
  }
}

bool RedisClient::tryConnect() {
  const timeval tv = toTimeval(options_.connect_timeout);
  redisContext* c = redisConnectWithTimeout(options_.endpoint.host.c_str(), options_.endpoint.port, tv);
  const auto now = std::chrono::steady_clock::now();
  if (c == nullptr || c->err) {
    last_error_ = c ? c->errstr : "cannot allocate a redis context";
    if (c) redisFree(c);
    backoff_ = backoff_.count() == 0 ? options_.backoff_min : std::min(backoff_ * 2, options_.backoff_max);
    next_attempt_ = now + backoff_;
    return false;
  }
  // Keepalive turns a silently vanished peer (network loss) into an error instead of a hang.
  redisEnableKeepAlive(c);
  ctx_ = c;
  backoff_ = std::chrono::milliseconds(0);
  ++connects_;
  script_sha_.clear();  // possibly a different (restarted) server: reload scripts lazily
  return true;
}

// An idle RESP connection never has bytes to read. If the socket is readable, the server closed it
// (restart, timeout) or it broke: reconnect before sending, rather than lose the next command to a
// connection that was already dead. This keeps a Redis restart from costing every pooled client one
// failed request.
static bool peerClosed(int fd) {
  pollfd p{fd, POLLIN, 0};
  if (poll(&p, 1, 0) <= 0) return false;
  if (p.revents & (POLLERR | POLLHUP | POLLNVAL)) return true;
  char byte;
  const ssize_t n = recv(fd, &byte, 1, MSG_PEEK | MSG_DONTWAIT);
  return n <= 0;  // 0 = orderly close; < 0 here = reset (EAGAIN cannot happen: poll said readable)
}

void RedisClient::ensureConnected() {
  if (ctx_ && peerClosed(ctx_->fd)) disconnect();
  if (ctx_) return;
  if (std::chrono::steady_clock::now() < next_attempt_)
    throw RedisUnavailable("redis " + options_.endpoint.url() + " unreachable: " + last_error_);
  if (!tryConnect()) throw RedisUnavailable("redis " + options_.endpoint.url() + " unreachable: " + last_error_);
}

bool RedisClient::waitConnected(std::chrono::steady_clock::time_point deadline) {
  while (!ctx_) {
    const auto now = std::chrono::steady_clock::now();
    if (now < next_attempt_) {
      if (next_attempt_ > deadline) return false;
      std::this_thread::sleep_until(next_attempt_);
    }
    if (tryConnect()) break;
    if (std::chrono::steady_clock::now() >= deadline) return false;
  }
  return true;
}

void RedisClient::fail(const std::string& what) {
  last_error_ = what;
  disconnect();
  // Back off from the moment of failure: the server just went away, reconnecting at once is pointless.
  backoff_ = backoff_.count() == 0 ? options_.backoff_min : std::min(backoff_ * 2, options_.backoff_max);
  next_attempt_ = std::chrono::steady_clock::now() + backoff_;
  throw RedisUnavailable("redis " + options_.endpoint.url() + ": " + what);
}

Reply RedisClient::roundTrip(const Args& args, std::chrono::milliseconds timeout) {
  ensureConnected();
  std::vector<const char*> argv;
  std::vector<std::size_t> lens;
  argv.reserve(args.size());
  lens.reserve(args.size());
  for (const auto& a : args) {
    argv.push_back(a.data());
    lens.push_back(a.size());
  }
  redisSetTimeout(ctx_, toTimeval(timeout));
  ReplyPtr r(redisCommandArgv(ctx_, int(argv.size()), argv.data(), lens.data()));
  if (!r) fail(ctx_->errstr[0] ? ctx_->errstr : "connection lost");
  Reply out = convert(static_cast<redisReply*>(r.get()));
  if (out.type == Reply::Type::Error) throw RedisError("redis " + (args.empty() ? "" : args[0]) + ": " + out.str);
  return out;
}

Reply RedisClient::command(const Args& args) { return roundTrip(args, options_.command_timeout); }

Reply RedisClient::command(std::initializer_list<std::string_view> args) {
  Args a;
  a.reserve(args.size());
  for (auto s : args) a.emplace_back(s);
  return command(a);
}

Reply RedisClient::blockingCommand(const Args& args, std::chrono::milliseconds extra) {
  return roundTrip(args, options_.command_timeout + extra);
}

std::vector<Reply> RedisClient::pipeline(const std::vector<Args>& commands) {
  ensureConnected();
  redisSetTimeout(ctx_, toTimeval(options_.command_timeout));
  for (const auto& args : commands) {
    std::vector<const char*> argv;
    std::vector<std::size_t> lens;
    for (const auto& a : args) {
      argv.push_back(a.data());
      lens.push_back(a.size());
    }
    if (redisAppendCommandArgv(ctx_, int(argv.size()), argv.data(), lens.data()) != REDIS_OK)
      fail("cannot buffer a pipelined command");
  }
  std::vector<Reply> out;
  out.reserve(commands.size());
  for (std::size_t i = 0; i < commands.size(); ++i) {
    void* raw = nullptr;
    if (redisGetReply(ctx_, &raw) != REDIS_OK || raw == nullptr)
      fail(ctx_->errstr[0] ? ctx_->errstr : "connection lost");
    ReplyPtr r(raw);
    out.push_back(convert(static_cast<redisReply*>(r.get())));
  }
  return out;
}

Reply RedisClient::eval(const std::string& script, const Args& keys, const Args& argv) {
  for (int attempt = 0; attempt < 2; ++attempt) {
    auto it = script_sha_.find(script);
    if (it == script_sha_.end()) {
      const Reply sha = command({"SCRIPT", "LOAD", script});
      it = script_sha_.emplace(script, sha.asString()).first;
    }
    Args a{"EVALSHA", it->second, std::to_string(keys.size())};
    a.insert(a.end(), keys.begin(), keys.end());
    a.insert(a.end(), argv.begin(), argv.end());
    try {
      return command(a);
    } catch (const RedisError& e) {
      // A restarted (or flushed) server forgot the script: load it again once.
      if (std::string_view(e.what()).find("NOSCRIPT") == std::string_view::npos) throw;
      script_sha_.erase(script);
    }
  }
  throw RedisError("redis: script cache keeps losing the script");
}

RedisPool::RedisPool(ClientOptions options, std::size_t size)
    : options_(std::move(options)), size_(std::max<std::size_t>(1, size)) {}

RedisPool::~RedisPool() = default;

RedisPool::Lease::~Lease() {
  if (pool_ && client_) pool_->giveBack(std::move(client_));
}

RedisPool::Lease RedisPool::lease() {
  std::unique_lock lock(mutex_);
  const auto deadline = std::chrono::steady_clock::now() + options_.command_timeout;
  while (idle_.empty() && created_ >= size_) {
    if (cv_.wait_until(lock, deadline) == std::cv_status::timeout && idle_.empty() && created_ >= size_)
      throw RedisUnavailable("redis: all " + std::to_string(size_) + " pooled connections are busy");
  }
  if (!idle_.empty()) {
    auto c = std::move(idle_.back());
    idle_.pop_back();
    return Lease(this, std::move(c));
  }
  ++created_;
  return Lease(this, std::make_unique<RedisClient>(options_));
}

void RedisPool::giveBack(std::unique_ptr<RedisClient> client) {
  {
    std::lock_guard lock(mutex_);
    idle_.push_back(std::move(client));
  }
  cv_.notify_one();
}

}  // namespace lucent::redis
