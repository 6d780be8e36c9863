// `lucent`: local rendering through the renderer core, and the REST API from the command line.
#include <CLI/CLI.hpp>

#include <cstdio>
#include <exception>
#include <iostream>

#include "client/Commands.h"
#include "renderer/core/Allocator.h"
#include "renderer/core/Error.h"

int main(int argc, char** argv) {
  lucent::retainLargeAllocations();
  using namespace lucent::cli;
  CLI::App app{"Lucent renderer: local render and client of lucentd"};
  app.require_subcommand(1);

  RenderArgs render;
  auto* r = app.add_subcommand("render", "render a scene locally");
  r->add_option("scene", render.scene, "scene JSON")->required();
  r->add_option("-o,--output", render.output, "output image (.png or .exr)")->required();
  r->add_option("--spp", render.spp, "samples per pixel (overrides render.spp)");
  r->add_option("--seconds", render.seconds, "time budget in seconds");
  r->add_option("--adaptive", render.adaptive,
                "adaptive sampling with this noise threshold (render.adaptive.threshold; 0 = off), spp is then the most");
  r->add_option("--adaptive-min-spp", render.adaptive_min_spp, "samples before a pixel's first test (render.adaptive.min_spp)");
  r->add_option("--mode", render.mode, "path | whitted | raster | auto");
  r->add_option("--threads", render.threads, "worker threads (default: all cores)");
  r->add_option("--stats", render.stats, "write render statistics JSON here");
  r->add_option("--plan", render.plan, "auto | full")->check(CLI::IsMember({"auto", "full"}));
  r->add_flag("--denoise", render.denoise, "denoise the image (render.denoise: true)");
  r->add_flag("--quiet", render.quiet, "no progress bar");
  r->add_option("--max-job-memory", render.max_job_memory,
                "memory budget of the render, bytes or with KiB/MiB/GiB (default: half of this machine's memory)");

  std::string assetsScene;
  bool assetsJson = false;
  auto* assets = app.add_subcommand("assets", "list the files a scene references, with their dependencies");
  assets->add_option("scene", assetsScene, "scene JSON")->required();
  assets->add_flag("--json", assetsJson, "as JSON: name, bytes, path per file");

  RemoteArgs remote;
  std::string id;
  SubmitArgs sub;
  auto addServer = [&](CLI::App* sub) {
    sub->add_option("--server", remote.server, "lucentd URL");
    sub->add_option("--token-file", remote.token_file, "file holding a bearer token");
  };
  auto* submit = app.add_subcommand("submit", "submit a scene (uploading the files it references) or a .glb to lucentd");
  submit->add_option("scene", sub.scene, "scene JSON, or a .glb model")->required();
  submit->add_flag("--watch", sub.watch, "follow the job's progress until it ends");
  submit->add_option("-o,--output", sub.output, "with --watch: write the final image here");
  submit->add_flag("--no-upload", sub.no_upload,
                   "send the scene alone (its files are in the server's --assets folder)");
  submit->add_option("--width", sub.width, "film width (overrides film.width)");
  submit->add_option("--height", sub.height, "film height (overrides film.height)");
  submit->add_option("--spp", sub.spp, "samples per pixel (overrides render.spp)");
  submit->add_option("--seconds", sub.seconds, "time budget in seconds");
  submit->add_option("--mode", sub.mode, "path | whitted | raster | auto");
  addServer(submit);
  auto* status = app.add_subcommand("status", "show a job");
  status->add_option("id", id)->required();
  addServer(status);
  auto* cancel = app.add_subcommand("cancel", "cancel a job");
  cancel->add_option("id", id)->required();
  addServer(cancel);
  auto* jobs = app.add_subcommand("jobs", "list jobs, newest first");
  addServer(jobs);

  try {
    app.parse(argc, argv);
  } catch (const CLI::ParseError& e) {
    int code = app.exit(e);
    return code == 0 ? 0 : 2;
  }

  try {
    if (*r) return runRender(render);
    if (*assets) return runAssets(assetsScene, assetsJson);
    if (*submit) return runSubmit(remote, sub);
    if (*status) return runStatus(remote, id);
    if (*cancel) return runCancel(remote, id);
    if (*jobs) return runJobs(remote);
  } catch (const lucent::SceneError& e) {
    // An error about one value names its JSON pointer; one about the whole input (a missing file, not
    // JSON at all) has none, and the line is then just `error: message`.
    if (e.pointer().empty()) std::fprintf(stderr, "error: %s\n", e.what());
    else std::fprintf(stderr, "error: %s: %s\n", e.pointer().c_str(), e.what());
    return 2;
  } catch (const std::exception& e) {
    std::fprintf(stderr, "error: %s\n", e.what());
    return 1;
  }
  return 1;
}
