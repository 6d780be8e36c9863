#pragma once
// A private redis-server for one test: a free loopback port, its own temp dir, AOF with fsync on every
// write (so a SIGKILL loses nothing, as in production), no RDB snapshots. Killed at the end.
#include <filesystem>
#include <string>
#include <sys/types.h>

#include "server/jobs/redis/RedisClient.h"

namespace lucent::test {

class RedisServer {
public:
  RedisServer();  // starts it and waits until it answers PING (throws on failure)
  ~RedisServer();
  RedisServer(const RedisServer&) = delete;
  RedisServer& operator=(const RedisServer&) = delete;

  int port() const { return port_; }
  std::string url() const { return "redis://127.0.0.1:" + std::to_string(port_); }
  redis::ClientOptions clientOptions() const;
  const std::filesystem::path& dir() const { return dir_; }

  void kill9();   // SIGKILL and reap
  void start();   // (re)start on the same port and dir: the AOF is replayed
  bool running() const { return pid_ > 0; }

private:
  int port_ = 0;
  std::filesystem::path dir_;
  pid_t pid_ = -1;
};

int freeLoopbackPort();

}  // namespace lucent::test
