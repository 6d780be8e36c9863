// `lucent submit|status|cancel|jobs`: the REST API of lucentd from the command line, over HTTP only
// (CONTRACT §4). Errors from the server keep their meaning: 400/413/422 are the user's input (exit 2,
// `error: <pointer>: <message>`), everything else exits 1.
#include <httplib.h>
#include <unistd.h>

#include <cmath>
#include <cstdio>
#include <fstream>
#include <nlohmann/json.hpp>
#include <sstream>

#include "client/Commands.h"
#include "renderer/core/Error.h"

namespace lucent::cli {
using nlohmann::json;

namespace {

std::string readFile(const std::string& path) {
  std::ifstream in(path, std::ios::binary);
  if (!in) throw SceneError("", "cannot read " + path);
  std::ostringstream ss;
  ss << in.rdbuf();
  return ss.str();
}

struct Remote {
  explicit Remote(const RemoteArgs& a) : client(a.server) {
    if (!client.is_valid()) throw Error("bad --server URL: " + a.server);
    client.set_connection_timeout(5);
    client.set_read_timeout(60);
    if (!a.token_file.empty()) {
      std::string t = readFile(a.token_file);
      while (!t.empty() && (t.back() == '\n' || t.back() == '\r' || t.back() == ' ')) t.pop_back();
      headers.emplace("Authorization", "Bearer " + t);
    }
  }
  httplib::Client client;
  httplib::Headers headers;
};

// Turns a non-2xx answer into the matching exception (SceneError for the caller's input).
[[noreturn]] void fail(const httplib::Result& res, const std::string& what) {
  if (!res) throw Error(what + ": " + httplib::to_string(res.error()));
  std::string message = "HTTP " + std::to_string(res->status);
  std::string pointer;
  json j = json::parse(res->body, nullptr, false);
  if (j.is_object() && j.contains("error") && j["error"].is_object()) {
    message = j["error"].value("message", message);
    pointer = j["error"].value("pointer", "");
  }
  if (res->status == 400 || res->status == 413 || res->status == 422)
    throw SceneError(pointer, message, res->status == 413 ? SceneError::Kind::TooLarge : SceneError::Kind::Invalid);
  throw Error(what + ": " + message);
}

json getJson(Remote& r, const std::string& path) {
  auto res = r.client.Get(path.c_str(), r.headers);
  if (!res || res->status != 200) fail(res, "GET " + path);
  return json::parse(res->body);
}

std::string num(const json& j, const char* key, int precision = 1) {
  if (!j.contains(key) || !j[key].is_number()) return "-";
  char buf[32];
  std::snprintf(buf, sizeof buf, "%.*f", precision, j[key].get<double>());
  return buf;
}

void drawBar(const json& progress, const json& status, bool tty) {
  if (!progress.is_object()) return;
  double spp = progress.value("spp", 0.0), target = progress.value("target_spp", 0.0);
  double fraction = progress.contains("fraction") && progress["fraction"].is_number() ? progress["fraction"].get<double>()
                    : target > 0 ? spp / target
                                 : 0.0;
  fraction = std::clamp(fraction, 0.0, 1.0);
  const int width = 30;
  int filled = static_cast<int>(std::lround(fraction * width));
  std::string bar(filled, '#');
  bar.resize(width, ' ');
  std::string err = status.contains("error_estimate") && status["error_estimate"].is_number()
                        ? num(status, "error_estimate", 4)
                        : "-";
  std::fprintf(stderr, "%s[%s] %3d%%  spp %.0f/%.0f  %ss  eta %ss  error %s%s", tty ? "\r" : "", bar.c_str(),
               static_cast<int>(fraction * 100), spp, target, num(progress, "seconds").c_str(),
               num(progress, "eta_seconds").c_str(), err.c_str(), tty ? "   " : "\n");
  std::fflush(stderr);
}

}  // namespace

int runSubmit(const RemoteArgs& remote, const std::string& scene, bool watch, const std::string& output) {
  if (!output.empty() && !watch) throw SceneError("", "-o needs --watch (the image exists once the job ends)");
  bool exr = false;
  if (!output.empty()) {
    auto dot = output.rfind('.');
    std::string ext = dot == std::string::npos ? "" : output.substr(dot + 1);
    if (ext != "png" && ext != "exr") throw SceneError("", "-o must end in .png or .exr");
    exr = ext == "exr";
  }
  Remote r(remote);
  const std::string body = readFile(scene);
  auto res = r.client.Post("/v1/jobs", r.headers, body, "application/json");
  if (!res || res->status != 202) fail(res, "submit");
  const std::string id = json::parse(res->body).at("id").get<std::string>();
  std::printf("%s\n", id.c_str());
  std::fflush(stdout);
  if (!watch) return 0;

  // Follow the event stream; the bar redraws on every progress event.
  const bool tty = ::isatty(STDERR_FILENO);
  std::string buffer, finalType;
  json finalData;
  r.client.set_read_timeout(120);
  auto stream = r.client.Get(("/v1/jobs/" + id + "/events").c_str(), r.headers,
                             [&](const char* data, std::size_t len) {
                               buffer.append(data, len);
                               std::size_t end;
                               while ((end = buffer.find("\n\n")) != std::string::npos) {
                                 std::string frame = buffer.substr(0, end);
                                 buffer.erase(0, end + 2);
                                 std::string type, payload;
                                 std::istringstream lines(frame);
                                 for (std::string line; std::getline(lines, line);) {
                                   if (line.rfind("event: ", 0) == 0) type = line.substr(7);
                                   else if (line.rfind("data: ", 0) == 0) payload += line.substr(6);
                                 }
                                 if (type.empty()) continue;  // keepalive comment
                                 json j = json::parse(payload, nullptr, false);
                                 if (type == "progress" && j.is_object() && j.contains("progress"))
                                   drawBar(j["progress"], j, tty);
                                 if (type == "done" || type == "failed" || type == "cancelled") {
                                   finalType = type;
                                   finalData = j;
                                   return false;  // stop reading
                                 }
                               }
                               return true;
                             });
  if (finalType.empty()) {
    if (!stream) throw Error("event stream: " + httplib::to_string(stream.error()));
    if (stream->status != 200) fail(stream, "events");
    throw Error("event stream ended before the job did");
  }
  if (finalData.is_object() && finalData.contains("progress")) drawBar(finalData["progress"], finalData, tty);
  if (tty) std::fprintf(stderr, "\n");
  std::fprintf(stderr, "%s %s\n", id.c_str(), finalType.c_str());
  if (!output.empty() && finalType != "failed") {
    auto img = r.client.Get(("/v1/jobs/" + id + "/image?format=" + std::string(exr ? "exr" : "png")).c_str(), r.headers);
    if (!img || img->status != 200) fail(img, "image");
    std::string tmp = output + ".tmp";
    {
      std::ofstream out(tmp, std::ios::binary);
      out.write(img->body.data(), static_cast<std::streamsize>(img->body.size()));
      if (!out) throw Error("cannot write " + output);
    }
    if (std::rename(tmp.c_str(), output.c_str()) != 0) throw Error("cannot write " + output);
  }
  if (finalType == "failed") {
    std::string why = finalData.is_object() ? finalData.value("error", std::string("failed")) : "failed";
    throw Error("job failed: " + why);
  }
  return finalType == "done" ? 0 : 1;
}

int runStatus(const RemoteArgs& remote, const std::string& id) {
  Remote r(remote);
  std::printf("%s\n", getJson(r, "/v1/jobs/" + id).dump(2).c_str());
  return 0;
}

int runCancel(const RemoteArgs& remote, const std::string& id) {
  Remote r(remote);
  auto res = r.client.Delete(("/v1/jobs/" + id).c_str(), r.headers);
  if (!res || res->status != 200) fail(res, "cancel");
  json j = json::parse(res->body);
  std::printf("%s %s\n", j.value("id", id).c_str(), j.value("state", "?").c_str());
  return 0;
}

int runJobs(const RemoteArgs& remote) {
  Remote r(remote);
  json list = getJson(r, "/v1/jobs");
  std::printf("%-16s  %-9s  %-7s  %12s  %8s\n", "ID", "STATE", "MODE", "SPP", "SECONDS");
  for (const auto& j : list) {
    const json p = j.value("progress", json::object());
    std::string spp = std::to_string(p.value("spp", 0)) + "/" + std::to_string(p.value("target_spp", 0));
    std::printf("%-16s  %-9s  %-7s  %12s  %8s\n", j.value("id", "").c_str(), j.value("state", "").c_str(),
                j.value("mode", "").c_str(), spp.c_str(), num(p, "seconds", 2).c_str());
  }
  return 0;
}

}  // namespace lucent::cli
