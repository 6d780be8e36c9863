#include "tests/server/ServerFixture.h"

#include <arpa/inet.h>
#include <fcntl.h>
#include <httplib.h>
#include <netinet/in.h>
#include <poll.h>
#include <signal.h>
#include <sys/socket.h>
#include <sys/wait.h>
#include <unistd.h>

#include <fstream>
#include <nlohmann/json.hpp>
#include <random>
#include <sstream>
#include <stdexcept>
#include <thread>

namespace lucent::test {
namespace fs = std::filesystem;

TempDir::TempDir(const std::string& tag) {
  std::random_device rd;
  path_ = fs::temp_directory_path() / ("lucent-" + tag + "-" + std::to_string(::getpid()) + "-" + std::to_string(rd()));
  fs::create_directories(path_);
}
TempDir::~TempDir() {
  std::error_code ec;
  fs::remove_all(path_, ec);
}

int freePort() {
  int fd = ::socket(AF_INET, SOCK_STREAM, 0);
  sockaddr_in a{};
  a.sin_family = AF_INET;
  a.sin_addr.s_addr = htonl(INADDR_LOOPBACK);
  a.sin_port = 0;
  if (::bind(fd, reinterpret_cast<sockaddr*>(&a), sizeof a) != 0) throw std::runtime_error("bind");
  socklen_t len = sizeof a;
  ::getsockname(fd, reinterpret_cast<sockaddr*>(&a), &len);
  ::close(fd);
  return ntohs(a.sin_port);
}

Lucentd::Lucentd(const fs::path& data, std::vector<std::string> args, int port)
    : data_(data), args_(std::move(args)), port_(port ? port : freePort()) {
  start();
}

void Lucentd::start() {
  std::vector<std::string> argv = {LUCENTD_PATH, "--host", "127.0.0.1", "--port", std::to_string(port_),
                                   "--data", data_.string()};
  bool hasAssets = false;
  for (auto& a : args_) hasAssets |= a == "--assets";
  if (!hasAssets) {
    argv.push_back("--assets");
    argv.push_back(data_.string());
  }
  argv.insert(argv.end(), args_.begin(), args_.end());
  fs::create_directories(data_);
  const std::string logPath = (data_ / "lucentd.log").string();
  pid_ = ::fork();
  if (pid_ == 0) {
    int fd = ::open(logPath.c_str(), O_WRONLY | O_CREAT | O_APPEND, 0644);
    ::dup2(fd, STDERR_FILENO);
    ::dup2(fd, STDOUT_FILENO);
    std::vector<char*> cargv;
    for (auto& a : argv) cargv.push_back(a.data());
    cargv.push_back(nullptr);
    ::execv(cargv[0], cargv.data());
    ::_exit(127);
  }
  auto deadline = std::chrono::steady_clock::now() + std::chrono::seconds(15);
  while (std::chrono::steady_clock::now() < deadline) {
    if (get(port_, "/healthz").status == 200) return;
    int st = 0;
    if (::waitpid(pid_, &st, WNOHANG) == pid_) {
      pid_ = -1;
      throw std::runtime_error("lucentd exited at start: " + log());
    }
    std::this_thread::sleep_for(std::chrono::milliseconds(30));
  }
  throw std::runtime_error("lucentd did not become healthy: " + log());
}

Lucentd::~Lucentd() { kill9(); }

void Lucentd::kill9() {
  if (pid_ <= 0) return;
  ::kill(pid_, SIGKILL);
  int st = 0;
  ::waitpid(pid_, &st, 0);
  pid_ = -1;
}

int Lucentd::terminate() {
  if (pid_ <= 0) return -1;
  ::kill(pid_, SIGTERM);
  int st = 0;
  ::waitpid(pid_, &st, 0);
  pid_ = -1;
  return WIFEXITED(st) ? WEXITSTATUS(st) : 128 + WTERMSIG(st);
}

long Lucentd::rssKiB() const {
  std::ifstream in("/proc/" + std::to_string(pid_) + "/status");
  for (std::string line; std::getline(in, line);)
    if (line.rfind("VmRSS:", 0) == 0) return std::stol(line.substr(6));
  return -1;
}

std::string Lucentd::log() const {
  std::ifstream in(data_ / "lucentd.log");
  std::stringstream ss;
  ss << in.rdbuf();
  return ss.str();
}

std::string Reply::header(const std::string& name) const {
  for (const auto& [k, v] : headers)
    if (strcasecmp(k.c_str(), name.c_str()) == 0) return v;
  return {};
}

namespace {
httplib::Headers toHeaders(const std::map<std::string, std::string>& h) {
  httplib::Headers out;
  for (const auto& [k, v] : h) out.emplace(k, v);
  return out;
}
Reply toReply(const httplib::Result& r) {
  Reply out;
  if (!r) return out;
  out.status = r->status;
  out.body = r->body;
  for (const auto& [k, v] : r->headers) out.headers.emplace(k, v);
  return out;
}
httplib::Client client(int port) {
  httplib::Client c("127.0.0.1", port);
  c.set_connection_timeout(5);
  c.set_read_timeout(30);
  return c;
}
}  // namespace

Reply get(int port, const std::string& path, const std::map<std::string, std::string>& headers) {
  auto c = client(port);
  return toReply(c.Get(path.c_str(), toHeaders(headers)));
}
Reply post(int port, const std::string& path, const std::string& body, const std::map<std::string, std::string>& headers) {
  auto c = client(port);
  return toReply(c.Post(path.c_str(), toHeaders(headers), body, "application/json"));
}
Reply del(int port, const std::string& path, const std::map<std::string, std::string>& headers) {
  auto c = client(port);
  return toReply(c.Delete(path.c_str(), toHeaders(headers)));
}
Reply put(int port, const std::string& path, const std::string& body, const std::map<std::string, std::string>& headers) {
  auto c = client(port);
  return toReply(c.Put(path.c_str(), toHeaders(headers), body, "application/octet-stream"));
}
Reply head(int port, const std::string& path, const std::map<std::string, std::string>& headers) {
  auto c = client(port);
  return toReply(c.Head(path.c_str(), toHeaders(headers)));
}

std::vector<SseEvent> readEvents(int port, const std::string& id, std::chrono::seconds timeout,
                                 const std::function<bool(const SseEvent&)>& onEvent) {
  std::vector<SseEvent> events;
  auto c = client(port);
  c.set_read_timeout(timeout.count());
  std::string buffer;
  auto deadline = std::chrono::steady_clock::now() + timeout;
  c.Get(("/v1/jobs/" + id + "/events").c_str(), [&](const char* data, std::size_t len) {
    buffer.append(data, len);
    for (std::size_t end; (end = buffer.find("\n\n")) != std::string::npos;) {
      std::string frame = buffer.substr(0, end);
      buffer.erase(0, end + 2);
      SseEvent e;
      std::istringstream lines(frame);
      for (std::string line; std::getline(lines, line);) {
        if (line.rfind("event: ", 0) == 0) e.type = line.substr(7);
        else if (line.rfind("data: ", 0) == 0) e.data += line.substr(6);
      }
      if (e.type.empty()) continue;
      events.push_back(e);
      if (onEvent && !onEvent(e)) return false;
      if (e.type == "done" || e.type == "failed" || e.type == "cancelled") return false;
    }
    return std::chrono::steady_clock::now() < deadline;
  });
  return events;
}

std::string stateOf(int port, const std::string& id) {
  Reply r = get(port, "/v1/jobs/" + id);
  if (r.status != 200) return "";
  auto j = nlohmann::json::parse(r.body, nullptr, false);
  return j.is_object() ? j.value("state", "") : "";
}

std::string waitState(int port, const std::string& id, const std::function<bool(const std::string&)>& pred,
                      std::chrono::milliseconds timeout) {
  auto deadline = std::chrono::steady_clock::now() + timeout;
  std::string s;
  while (std::chrono::steady_clock::now() < deadline) {
    s = stateOf(port, id);
    if (pred(s)) return s;
    std::this_thread::sleep_for(std::chrono::milliseconds(20));
  }
  return s;
}

std::string scene(int width, int height, int spp, double seconds, int maxDepth) {
  nlohmann::json render = {{"mode", "path"}, {"spp", spp}, {"max_depth", maxDepth}, {"seed", 0}};
  if (seconds > 0) render["seconds"] = seconds;
  nlohmann::json j = {
      {"film", {{"width", width}, {"height", height}}},
      {"camera", {{"type", "perspective"}, {"position", {0, 1, 4}}, {"look_at", {0, 1, 0}}, {"up", {0, 1, 0}}, {"fov_y", 40}}},
      {"render", render},
      {"materials",
       {{"white", {{"type", "diffuse"}, {"albedo", {0.8, 0.8, 0.8}}}},
        {"lamp", {{"type", "diffuse"}, {"albedo", {0, 0, 0}}, {"emission", {10, 10, 10}}}}}},
      {"shapes",
       {{{"type", "sphere"}, {"center", {0, 1, 0}}, {"radius", 1}, {"material", "white"}},
        {{"type", "mesh"}, {"positions", {-5, 0, -5, 5, 0, -5, 5, 0, 5, -5, 0, 5}}, {"indices", {0, 2, 1, 0, 3, 2}},
         {"material", "white"}},
        {{"type", "sphere"}, {"center", {0, 4, 0}}, {"radius", 0.5}, {"material", "lamp"}}}},
      {"lights", {{{"type", "point"}, {"position", {2, 5, 2}}, {"intensity", {30, 30, 30}}}}}};
  return j.dump();
}

bool isPng(const std::string& b, int width, int height) {
  static const std::string sig = "\x89PNG\r\n\x1a\n";
  if (b.size() < 33 || b.compare(0, 8, sig) != 0 || b.compare(12, 4, "IHDR") != 0) return false;
  auto be32 = [&](std::size_t o) {
    return (std::uint32_t(std::uint8_t(b[o])) << 24) | (std::uint32_t(std::uint8_t(b[o + 1])) << 16) |
           (std::uint32_t(std::uint8_t(b[o + 2])) << 8) | std::uint32_t(std::uint8_t(b[o + 3]));
  };
  return int(be32(16)) == width && int(be32(20)) == height;
}

bool isExr(const std::string& b) { return b.size() > 8 && b.compare(0, 4, "\x76\x2f\x31\x01") == 0; }

int connectLoopback(int port) {
  int fd = ::socket(AF_INET, SOCK_STREAM, 0);
  sockaddr_in a{};
  a.sin_family = AF_INET;
  a.sin_addr.s_addr = htonl(INADDR_LOOPBACK);
  a.sin_port = htons(static_cast<std::uint16_t>(port));
  if (::connect(fd, reinterpret_cast<sockaddr*>(&a), sizeof a) != 0) {
    ::close(fd);
    return -1;
  }
  return fd;
}

std::string readAll(int fd, std::chrono::milliseconds timeout) {
  std::string out;
  auto deadline = std::chrono::steady_clock::now() + timeout;
  char buf[4096];
  while (std::chrono::steady_clock::now() < deadline) {
    pollfd p{fd, POLLIN, 0};
    int left = static_cast<int>(std::chrono::duration_cast<std::chrono::milliseconds>(deadline - std::chrono::steady_clock::now()).count());
    if (::poll(&p, 1, std::max(left, 1)) <= 0) break;
    ssize_t n = ::recv(fd, buf, sizeof buf, 0);
    if (n <= 0) break;
    out.append(buf, static_cast<std::size_t>(n));
  }
  return out;
}

}  // namespace lucent::test
