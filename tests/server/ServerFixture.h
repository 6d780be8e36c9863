#pragma once
// Test helpers: a lucentd child process on a free loopback port with its own --data folder, plus small
// HTTP/SSE/PNG helpers. Each test starts its own server, so tests are independent and parallel-safe.
#include <sys/types.h>

#include <chrono>
#include <filesystem>
#include <functional>
#include <map>
#include <string>
#include <vector>

namespace lucent::test {

class TempDir {
public:
  explicit TempDir(const std::string& tag);
  ~TempDir();
  TempDir(const TempDir&) = delete;
  TempDir& operator=(const TempDir&) = delete;
  const std::filesystem::path& path() const { return path_; }

private:
  std::filesystem::path path_;
};

int freePort();

class Lucentd {
public:
  // Starts lucentd --host 127.0.0.1 --port <free> --data <data> plus `args`, waits for /healthz.
  Lucentd(const std::filesystem::path& data, std::vector<std::string> args = {}, int port = 0);
  ~Lucentd();  // SIGKILL if still running
  Lucentd(const Lucentd&) = delete;
  Lucentd& operator=(const Lucentd&) = delete;

  int port() const { return port_; }
  pid_t pid() const { return pid_; }
  std::string url() const { return "http://127.0.0.1:" + std::to_string(port_); }
  void kill9();
  int terminate();              // SIGTERM, wait; returns the exit status
  long rssKiB() const;          // VmRSS of the process
  std::string log() const;      // its stderr so far

private:
  void start();
  std::filesystem::path data_;
  std::vector<std::string> args_;
  int port_;
  pid_t pid_ = -1;
};

struct Reply {
  int status = 0;  // 0 = no answer (connection failed)
  std::string body;
  std::multimap<std::string, std::string> headers;  // as received
  std::string header(const std::string& name) const;
};

Reply get(int port, const std::string& path, const std::map<std::string, std::string>& headers = {});
Reply post(int port, const std::string& path, const std::string& body,
           const std::map<std::string, std::string>& headers = {});
Reply del(int port, const std::string& path, const std::map<std::string, std::string>& headers = {});
Reply put(int port, const std::string& path, const std::string& body,
          const std::map<std::string, std::string>& headers = {});
Reply head(int port, const std::string& path, const std::map<std::string, std::string>& headers = {});

struct SseEvent {
  std::string type, data;
};
// Reads the job's event stream until a final event (done/failed/cancelled) or the timeout.
// `onEvent` sees each event as it arrives (return false to stop early).
std::vector<SseEvent> readEvents(int port, const std::string& id, std::chrono::seconds timeout,
                                 const std::function<bool(const SseEvent&)>& onEvent = {});

// Polls GET /v1/jobs/ID until `pred(state)` or the timeout; returns the last state.
std::string waitState(int port, const std::string& id, const std::function<bool(const std::string&)>& pred,
                      std::chrono::milliseconds timeout);
std::string stateOf(int port, const std::string& id);

// A small scene: width x height, spp samples, optional time budget.
std::string scene(int width, int height, int spp, double seconds = 0, int maxDepth = 3);

bool isPng(const std::string& bytes, int width, int height);  // signature + IHDR size
bool isExr(const std::string& bytes);                        // magic number

// Raw socket: sends `request` (possibly in pieces by the caller), reads the answer until close/timeout.
int connectLoopback(int port);
std::string readAll(int fd, std::chrono::milliseconds timeout);

}  // namespace lucent::test
