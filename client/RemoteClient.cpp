#include "client/RemoteClient.h"

#include <fstream>
#include <sstream>

#include "renderer/core/Error.h"

namespace lucent::cli {
using nlohmann::json;

std::string readFile(const std::string& path) {
  std::ifstream in(path, std::ios::binary);
  if (!in) throw SceneError("", "cannot read " + path);
  std::ostringstream ss;
  ss << in.rdbuf();
  return ss.str();
}

Remote::Remote(const RemoteArgs& a) : client(a.server) {
  if (!client.is_valid()) throw Error("bad --server URL: " + a.server);
  client.set_connection_timeout(5);
  client.set_read_timeout(60);
  client.set_write_timeout(60);
  if (!a.token_file.empty()) {
    std::string t = readFile(a.token_file);
    while (!t.empty() && (t.back() == '\n' || t.back() == '\r' || t.back() == ' ')) t.pop_back();
    headers.emplace("Authorization", "Bearer " + t);
  }
}

void fail(const httplib::Result& res, const std::string& what, const std::string& fallbackPointer) {
  if (!res) throw Error(what + ": " + httplib::to_string(res.error()));
  std::string message = "HTTP " + std::to_string(res->status);
  std::string pointer = fallbackPointer;
  json j = json::parse(res->body, nullptr, false);
  if (j.is_object() && j.contains("error") && j["error"].is_object()) {
    const json& e = j["error"];
    message = e.value("message", message);
    if (e.contains("pointer") && e["pointer"].is_string()) pointer = e["pointer"].get<std::string>();
    if (res->status == 424 && e.contains("missing") && e["missing"].is_array()) {
      std::vector<std::string> missing;
      for (const json& m : e["missing"])
        if (m.is_string()) missing.push_back(m.get<std::string>());
      throw SceneError(pointer.empty() ? "/assets" : pointer, message, std::move(missing));
    }
  }
  switch (res->status) {
    case 400:
    case 422: throw SceneError(pointer, message, SceneError::Kind::Invalid);
    case 413: throw SceneError(pointer, message, SceneError::Kind::TooLarge);
    case 424: throw SceneError(pointer.empty() ? "/assets" : pointer, message, std::vector<std::string>{});
    default: throw Error(what + ": " + message);
  }
}

json getJson(Remote& r, const std::string& path) {
  auto res = r.client.Get(path.c_str(), r.headers);
  if (!res || res->status != 200) fail(res, "GET " + path);
  return json::parse(res->body);
}

}  // namespace lucent::cli
