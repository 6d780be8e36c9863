#include "client/Uploads.h"

#include <unistd.h>

#include <chrono>
#include <cstdio>
#include <fstream>
#include <set>

#include "client/Sha256.h"
#include "renderer/core/Error.h"
#include "renderer/core/Utf8.h"

namespace lucent::cli {
using nlohmann::json;
namespace fs = std::filesystem;

namespace {

constexpr std::size_t kMissingBatch = 10000;            // digests per POST /v1/blobs/missing (the server's cap)
constexpr std::uint64_t kBarFrom = std::uint64_t(4) << 20;  // smaller uploads draw no bar

// The upload's progress on stderr: redrawn at most 10 times a second, on a terminal only.
class Progress {
 public:
  explicit Progress(std::uint64_t total)
      : total_(total), on_(total >= kBarFrom && ::isatty(STDERR_FILENO)), start_(std::chrono::steady_clock::now()) {}
  ~Progress() {
    if (on_ && drawn_) std::fprintf(stderr, "\n");
  }
  void add(std::uint64_t n) {
    done_ += n;
    const auto now = std::chrono::steady_clock::now();
    if (!on_ || (drawn_ && now - last_ < std::chrono::milliseconds(100) && done_ < total_)) return;
    last_ = now;
    drawn_ = true;
    const double f = total_ ? double(done_) / double(total_) : 1.0;
    const double s = std::chrono::duration<double>(now - start_).count();
    const int width = 30, filled = static_cast<int>(f * width + 0.5);
    std::string bar(std::size_t(filled), '#');
    bar.resize(width, ' ');
    std::fprintf(stderr, "\rupload [%s] %3d%%  %.1f/%.1f MiB  %.1f MiB/s   ", bar.c_str(), static_cast<int>(f * 100),
                 double(done_) / 1048576.0, double(total_) / 1048576.0, s > 0 ? double(done_) / 1048576.0 / s : 0.0);
    std::fflush(stderr);
  }

 private:
  std::uint64_t total_, done_ = 0;
  bool on_, drawn_ = false;
  std::chrono::steady_clock::time_point start_, last_;
};

// A request body streamed from the file in 256 KiB pieces.
httplib::ContentProvider fileBody(const std::shared_ptr<std::ifstream>& in, Progress& progress) {
  return [in, &progress, buf = std::make_shared<std::vector<char>>(256 << 10)](std::size_t offset, std::size_t length,
                                                                              httplib::DataSink& sink) {
    in->seekg(static_cast<std::streamoff>(offset));
    in->read(buf->data(), static_cast<std::streamsize>(std::min(length, buf->size())));
    const auto n = static_cast<std::size_t>(in->gcount());
    if (n == 0) return false;  // the file shrank since it was measured: the request is abandoned
    sink.write(buf->data(), n);
    progress.add(n);
    return true;
  };
}

std::shared_ptr<std::ifstream> openFile(const fs::path& file) {
  auto in = std::make_shared<std::ifstream>(file, std::ios::binary);
  if (!*in) throw Error("cannot read " + file.string());
  return in;
}

}  // namespace

std::string pointerToken(const std::string& name) {
  std::string out;
  for (char c : name) {
    if (c == '~') out += "~0";
    else if (c == '/') out += "~1";
    else out += c;
  }
  return out;
}

std::vector<HashedFile> hashFiles(const std::vector<SceneFile>& files) {
  std::vector<HashedFile> out;
  for (const SceneFile& f : files) {
    std::error_code ec;
    const auto size = fs::file_size(f.path, ec);
    if (ec) throw Error("cannot read " + f.path.string() + ": " + ec.message());
    out.push_back({f.name, f.path, sha256File(f.path), size});
  }
  return out;
}

void uploadFiles(Remote& r, const std::vector<HashedFile>& files, UploadReport& report) {
  std::uint64_t total = 0;
  for (const HashedFile& f : files) total += f.size;
  Progress progress(total);
  for (const HashedFile& f : files) {
    const auto in = openFile(f.path);
    auto res = r.client.Put(("/v1/blobs/" + f.digest).c_str(), r.headers, static_cast<std::size_t>(f.size),
                            fileBody(in, progress), "application/octet-stream");
    if (!res || (res->status != 201 && res->status != 200)) fail(res, "upload of " + f.name, "/assets/" + pointerToken(f.name));
    ++report.uploaded;
    report.uploaded_bytes += f.size;
  }
}

UploadReport uploadMissing(Remote& r, const std::vector<HashedFile>& files) {
  UploadReport report;
  report.files = files.size();
  std::map<std::string, const HashedFile*> byDigest;  // one upload per content, whatever its names
  for (const HashedFile& f : files) {
    report.bytes += f.size;
    byDigest.emplace(f.digest, &f);
  }
  std::vector<std::string> digests;
  for (const auto& [d, f] : byDigest) digests.push_back(d);
  std::set<std::string> missing;
  for (std::size_t i = 0; i < digests.size(); i += kMissingBatch) {
    const json ask = {{"blobs", std::vector<std::string>(digests.begin() + long(i),
                                                         digests.begin() + long(std::min(digests.size(), i + kMissingBatch)))}};
    auto res = r.client.Post("/v1/blobs/missing", r.headers, ask.dump(), "application/json");
    if (!res || res->status != 200) fail(res, "POST /v1/blobs/missing");
    const json answer = json::parse(res->body, nullptr, false);
    if (!answer.is_object() || !answer.contains("missing") || !answer["missing"].is_array())
      throw Error("POST /v1/blobs/missing: the answer has no \"missing\" list");
    for (const json& d : answer["missing"])
      if (d.is_string()) missing.insert(d.get<std::string>());
  }
  std::vector<HashedFile> send;
  for (const auto& [d, f] : byDigest)
    if (missing.count(d)) send.push_back(*f);
  uploadFiles(r, send, report);
  return report;
}

std::string withAssets(const std::string& scene, const std::vector<HashedFile>& files) {
  json manifest = json::object();
  for (const HashedFile& f : files) {
    if (!isValidUtf8(f.name))
      throw SceneError("", "the file name '" + f.name + "' is not UTF-8, which a scene's \"assets\" names must be");
    manifest[f.name] = "sha256:" + f.digest;
  }
  std::size_t i = scene.compare(0, 3, "\xEF\xBB\xBF") == 0 ? 3 : 0;
  while (i < scene.size() && (scene[i] == ' ' || scene[i] == '\t' || scene[i] == '\n' || scene[i] == '\r')) ++i;
  if (i >= scene.size() || scene[i] != '{') throw SceneError("", "the scene document is not a JSON object");
  std::size_t j = i + 1;
  while (j < scene.size() && (scene[j] == ' ' || scene[j] == '\t' || scene[j] == '\n' || scene[j] == '\r')) ++j;
  const bool empty = j < scene.size() && scene[j] == '}';
  return scene.substr(0, i + 1) + "\"assets\": " + manifest.dump() + (empty ? "" : ", ") + scene.substr(i + 1);
}

httplib::Result postFile(Remote& r, const std::string& path, const fs::path& file, const std::string& contentType) {
  std::error_code ec;
  const auto size = fs::file_size(file, ec);
  if (ec) throw SceneError("", "cannot read " + file.string() + ": " + ec.message());
  const auto in = openFile(file);
  Progress progress(size);
  return r.client.Post(path.c_str(), r.headers, static_cast<std::size_t>(size), fileBody(in, progress), contentType);
}

}  // namespace lucent::cli
