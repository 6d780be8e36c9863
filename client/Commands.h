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
  std::optional<double> adaptive;        // threshold; 0 turns the scene's adaptive sampling off
  std::optional<int> adaptive_min_spp;
  std::optional<std::string> mode;
  std::optional<int> threads;
  std::optional<std::string> stats;
  std::string plan = "auto";
  bool denoise = false;  // render.denoise
  bool quiet = false;
  std::optional<std::string> max_job_memory;  // bytes (MiB / GiB suffixes); default half of the memory
};
int runRender(const RenderArgs& args);

// Lists the files the scene references with their dependencies (sizes and logical names; --json: also paths).
int runAssets(const std::string& scene, bool asJson);

struct RemoteArgs {
  std::string server = "http://127.0.0.1:8080";
  std::string token_file;  // optional bearer token
};
struct SubmitArgs {
  std::string scene;   // a scene JSON (its files uploaded) or a .glb (the one-request job)
  bool watch = false;
  std::string output;  // with watch
  bool no_upload = false;  // send the scene alone: its files are in the server's --assets folder
  // Overrides: a .glb job's query; a scene's film and render settings.
  std::optional<int> width, height, spp;
  std::optional<double> seconds;
  std::optional<std::string> mode;
};
int runSubmit(const RemoteArgs& remote, const SubmitArgs& args);
int runStatus(const RemoteArgs& remote, const std::string& id);
int runCancel(const RemoteArgs& remote, const std::string& id);
int runJobs(const RemoteArgs& remote);

}  // namespace lucent::cli
