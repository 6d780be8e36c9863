#pragma once
// The HTTP side of `lucent`'s REST commands (RemoteCommands.cpp, Uploads.cpp): a client for --server
// with its bearer token, and the mapping of a server's error envelope to the CLI's exit codes (the
// user's input: SceneError, exit 2; anything else: Error, exit 1).
#include <httplib.h>

#include <nlohmann/json.hpp>
#include <string>

#include "client/Commands.h"

namespace lucent::cli {

struct Remote {
  explicit Remote(const RemoteArgs& a);
  httplib::Client client;
  httplib::Headers headers;
};

// The file's bytes (SceneError when it cannot be read: the user named it).
std::string readFile(const std::string& path);

// Turns a non-2xx answer into the matching exception: 400/413/422/424 are the caller's input (424
// missing_assets names the files in the message), anything else exits 1. `pointer` is used when the
// answer has none (an upload's: the manifest entry it was for).
[[noreturn]] void fail(const httplib::Result& res, const std::string& what, const std::string& pointer = "");

nlohmann::json getJson(Remote& r, const std::string& path);

}  // namespace lucent::cli
