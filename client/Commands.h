#pragma once
// The `lucent` subcommands. main.cpp only parses flags and maps exceptions to exit codes
// (SceneError -> 2 with `error: <pointer>: <message>`, anything else -> 1).
#include <optional>
#include <string>

namespace lucent::cli {

struct RenderArgs {
  std::string scene;
  std::string output;
  std::optional<int> spp;
  std::optional<double> seconds;
  std::optional<std::string> mode;
  std::optional<int> threads;
  std::optional<std::string> stats;
  std::string plan = "auto";
  bool quiet = false;
  std::optional<std::string> max_job_memory;  // bytes (MiB / GiB suffixes); default half of the memory
};
int runRender(const RenderArgs& args);

struct RemoteArgs {
  std::string server = "http://127.0.0.1:8080";
  std::string token_file;  // optional bearer token
};
int runSubmit(const RemoteArgs& remote, const std::string& scene, bool watch, const std::string& output);
int runStatus(const RemoteArgs& remote, const std::string& id);
int runCancel(const RemoteArgs& remote, const std::string& id);
int runJobs(const RemoteArgs& remote);

}  // namespace lucent::cli
