// `lucent submit|status|cancel|jobs`: the REST API of lucentd from the command line, over HTTP only
// (CONTRACT §4, §6). `submit` uploads what a scene references (Uploads.cpp) or sends a .glb alone.
// Errors from the server keep their meaning: 400/413/422/424 are the user's input (exit 2,
// `error: <pointer>: <message>`), everything else exits 1.
#include <unistd.h>

#include <cmath>
#include <cstdio>
#include <fstream>
#include <nlohmann/json.hpp>
#include <set>
#include <sstream>

#include "client/Commands.h"
#include "client/RemoteClient.h"
#include "client/Uploads.h"
#include "renderer/core/Error.h"

namespace lucent::cli {
using nlohmann::json;

namespace {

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

namespace {

std::string byteSize(std::uint64_t n) {
  char buf[32];
  if (n < 1024) std::snprintf(buf, sizeof buf, "%llu B", static_cast<unsigned long long>(n));
  else if (n < (1u << 20)) std::snprintf(buf, sizeof buf, "%.1f KiB", double(n) / 1024.0);
  else if (n < (1u << 30)) std::snprintf(buf, sizeof buf, "%.1f MiB", double(n) / 1048576.0);
  else std::snprintf(buf, sizeof buf, "%.2f GiB", double(n) / 1073741824.0);
  return buf;
}

bool isGlb(const std::string& file) {
  std::ifstream in(file, std::ios::binary);
  char magic[4] = {};
  return in.read(magic, 4) && std::string(magic, 4) == "glTF";
}

// A .glb alone: one request, the overrides as its query (the server makes the scene: docs/api.md).
std::string submitGlb(Remote& r, const SubmitArgs& a) {
  std::string query;
  auto add = [&](const char* key, const std::string& value) {
    query.append(query.empty() ? "?" : "&").append(key).append("=").append(value);
  };
  if (a.width) add("width", std::to_string(*a.width));
  if (a.height) add("height", std::to_string(*a.height));
  if (a.spp) add("spp", std::to_string(*a.spp));
  if (a.seconds) add("seconds", json(*a.seconds).dump());
  if (a.mode) add("mode", httplib::detail::encode_query_param(*a.mode));
  auto res = postFile(r, "/v1/jobs" + query, a.scene, "model/gltf-binary");
  if (!res || res->status != 202) fail(res, "submit");
  return json::parse(res->body).at("id").get<std::string>();
}

// The scene's own text, or, with overrides, the document with them set (as `lucent render` applies its own).
std::string sceneText(const SubmitArgs& a) {
  std::string body = readFile(a.scene);
  if (!a.width && !a.height && !a.spp && !a.seconds && !a.mode) return body;
  json doc = json::parse(body, nullptr, false);
  if (!doc.is_object()) return body;  // the server says what is wrong with it
  if (a.width) doc["film"]["width"] = *a.width;
  if (a.height) doc["film"]["height"] = *a.height;
  if (a.spp) doc["render"]["spp"] = *a.spp;
  if (a.seconds) doc["render"]["seconds"] = *a.seconds;
  if (a.mode) doc["render"]["mode"] = *a.mode;
  return doc.dump(1);
}

// A scene JSON: the files it references (found in the scene file's folder by the parser's own walk) are
// hashed, the ones the server lacks uploaded, and the scene sent with its "assets" manifest.
std::string submitScene(Remote& r, const SubmitArgs& a) {
  std::string body = sceneText(a);
  const json doc = json::parse(body, nullptr, false);
  std::vector<HashedFile> files;
  if (!a.no_upload && doc.is_object() && !doc.contains("assets")) {
    std::vector<SceneFile> found;
    try {
      found = sceneFiles(a.scene);
    } catch (const SceneError& e) {
      const std::string& p = e.pointer();
      if (p.size() < 5 || p.compare(p.size() - 5, 5, "/file") != 0) throw;
      throw SceneError(p, std::string(e.what()) +
                              " (lucent submit uploads the files a scene references from the scene file's folder; "
                              "--no-upload sends the scene alone, for files in the server's --assets folder)",
                       e.kind());
    }
    files = hashFiles(found);
  }
  UploadReport report;
  if (!files.empty()) {
    report = uploadMissing(r, files);
    body = withAssets(body, files);
    std::fprintf(stderr, "%zu file%s, %s: %zu uploaded (%s), %zu already on the server\n", report.files,
                 report.files == 1 ? "" : "s", byteSize(report.bytes).c_str(), report.uploaded,
                 byteSize(report.uploaded_bytes).c_str(), report.files - report.uploaded);
  }
  auto res = r.client.Post("/v1/jobs", r.headers, body, "application/json");
  if (res && res->status == 424 && !files.empty()) {
    // Blobs that went between the question and the job (collected, or another server behind the same
    // URL): the files the answer names are sent again, once.
    const json j = json::parse(res->body, nullptr, false);
    std::set<std::string> names;
    if (j.is_object() && j.contains("error") && j["error"].contains("missing") && j["error"]["missing"].is_array())
      for (const json& m : j["error"]["missing"])
        if (m.is_string()) names.insert(m.get<std::string>());
    std::vector<HashedFile> again;
    for (const HashedFile& f : files)
      if (names.count(f.name)) again.push_back(f);
    if (!again.empty()) {
      uploadFiles(r, again, report);
      res = r.client.Post("/v1/jobs", r.headers, body, "application/json");
    }
  }
  if (!res || res->status != 202) fail(res, "submit");
  return json::parse(res->body).at("id").get<std::string>();
}

}  // namespace

int runSubmit(const RemoteArgs& remote, const SubmitArgs& a) {
  const bool watch = a.watch;
  const std::string& output = a.output;
  if (!output.empty() && !watch) throw SceneError("", "-o needs --watch (the image exists once the job ends)");
  bool exr = false;
  if (!output.empty()) {
    auto dot = output.rfind('.');
    std::string ext = dot == std::string::npos ? "" : output.substr(dot + 1);
    if (ext != "png" && ext != "exr") throw SceneError("", "-o must end in .png or .exr");
    exr = ext == "exr";
  }
  Remote r(remote);
  const std::string id = isGlb(a.scene) ? submitGlb(r, a) : submitScene(r, a);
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
