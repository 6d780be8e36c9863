// Path tracer benchmark (issues 2 and 13): the Cornell box at 256x256, 64 spp. Prints, side by side
// in one run: Lucent's paths/s and rays/s at 1 and N threads, the two-process control (two
// single-thread renders at once: whether two cores were free), raw Embree's rays/s on the same scene
// and ray mix (EmbreeRays.h) and the ratio of the two. Never asserts speed.
//   build/bin/bench_pathtracer [scene.json | --builtin] [--threads N] [--res N] [--spp N] [--repeat N]
//                              [--embree-seconds S] [--embree-rays N] [--embree-only] [--packet-width W]
// --packet-width: Lucent's ray packets (TraceScene::forcePacketWidth; 1 = single-ray queries, 0 = the
// CPU's native width), for an A/B of the same binary.
#include <sys/resource.h>
#include <unistd.h>

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <filesystem>
#include <memory>
#include <string>
#include <vector>

#include "renderer/render/Render.h"
#include "renderer/scene/SceneParser.h"
#include "renderer/trace/TraceScene.h"
#include "tests/bench/pathtracer/CpuTime.h"
#include "tests/bench/pathtracer/EmbreeRays.h"
#include "tests/bench/pathtracer/NoisePerSample.h"
#include "tests/trace/SceneBuilders.h"

using namespace lucent;

namespace {

using bench::cpuSeconds;

struct Run {
  double seconds = 0, cpu = 0;
  double paths = 0, camera = 0, bounce = 0, shadow = 0;
  double rays() const { return camera + bounce + shadow; }
};

Run renderOnce(const SceneDesc& base, int threads, int spp) {
  auto s = std::make_shared<SceneDesc>(base);
  s->render.spp = spp;
  s->render.threads = threads;
  s->render.seconds.reset();
  s->render.target_error.reset();
  RenderSession session(s);
  StopToken stop;
  const double cpu0 = cpuSeconds();
  const RenderReport rep = render(session, {}, stop);
  Run r;
  r.cpu = cpuSeconds() - cpu0;
  r.seconds = rep.seconds;
  const Counters& c = rep.counters;
  r.paths = double(c[Counters::samples]);
  r.camera = double(c[Counters::camera_rays]);
  r.bounce = double(c[Counters::bounce_rays]);
  r.shadow = double(c[Counters::shadow_rays]);
  return r;
}

std::string loadAverage() {
  double l[3] = {0, 0, 0};
  if (getloadavg(l, 3) != 3) return "unknown";
  char buf[64];
  std::snprintf(buf, sizeof buf, "%.2f %.2f %.2f", l[0], l[1], l[2]);
  return buf;
}

std::string shellQuote(const std::string& s) {
  std::string out(1, '\'');
  for (char c : s) {
    if (c == '\'') out.append("'\\''");
    else out.push_back(c);
  }
  out.push_back('\'');
  return out;
}

// The control: two single-thread renders in two processes started together. If both take about the
// single-thread time, two cores were free while they ran.
std::vector<double> twoProcessControl(const std::vector<std::string>& childArgs) {
  std::string cmd = shellQuote(std::filesystem::read_symlink("/proc/self/exe").string());
  for (const std::string& a : childArgs) {
    cmd.push_back(' ');
    cmd.append(shellQuote(a));
  }
  FILE* p[2] = {popen(cmd.c_str(), "r"), popen(cmd.c_str(), "r")};
  std::vector<double> seconds;
  for (FILE* f : p) {
    if (!f) continue;
    double s = -1;
    if (std::fscanf(f, "seconds %lf", &s) != 1) s = -1;
    pclose(f);
    if (s > 0) seconds.push_back(s);
  }
  return seconds;
}

}  // namespace

int main(int argc, char** argv) {
  std::string commandLine;
  for (int i = 0; i < argc; ++i) {
    if (i > 0) commandLine.push_back(' ');
    commandLine.append(shellQuote(argv[i]));
  }
  std::filesystem::path scenePath = std::filesystem::path(LUCENT_SOURCE_DIR) / "scenes" / "cornell.json";
  int threads = 2, res = 256, spp = 64, repeat = 3;
  double embreeSeconds = 0.5;
  std::int64_t embreeRays = 1'048'576;
  bool child = false, embreeOnly = false;
  int packetWidth = 0;  // Lucent's ray packets: 0 = the CPU's native width (TraceScene::forcePacketWidth)
  bench::NoiseOptions noise;  // --noise-* (NoisePerSample.h)
  for (int i = 1; i < argc; ++i) {
    if (const int used = noise.parse(argc, argv, i)) i += used - 1;
    else if (!std::strcmp(argv[i], "--threads") && i + 1 < argc) threads = std::atoi(argv[++i]);
    else if (!std::strcmp(argv[i], "--res") && i + 1 < argc) res = std::atoi(argv[++i]);
    else if (!std::strcmp(argv[i], "--spp") && i + 1 < argc) spp = std::atoi(argv[++i]);
    else if (!std::strcmp(argv[i], "--repeat") && i + 1 < argc) repeat = std::max(1, std::atoi(argv[++i]));
    else if (!std::strcmp(argv[i], "--embree-seconds") && i + 1 < argc) embreeSeconds = std::atof(argv[++i]);
    else if (!std::strcmp(argv[i], "--embree-rays") && i + 1 < argc) embreeRays = std::atoll(argv[++i]);
    else if (!std::strcmp(argv[i], "--embree-only")) embreeOnly = true;  // the Embree part alone (profiling)
    else if (!std::strcmp(argv[i], "--packet-width") && i + 1 < argc) packetWidth = std::atoi(argv[++i]);
    else if (!std::strcmp(argv[i], "--child")) child = true;  // internal: one render, prints its seconds
    else if (!std::strcmp(argv[i], "--builtin")) scenePath.clear();  // the Cornell box of SceneBuilders.h
    else if (!std::strcmp(argv[i], "--help") || !std::strcmp(argv[i], "-h")) {
      std::printf(
          "usage: bench_pathtracer [scene.json | --builtin] [--threads N] [--res N] [--spp N] [--repeat N]\n"
          "         [--embree-seconds S] [--embree-rays N] [--embree-only] [--packet-width 0|1|4|8|16]\n"
          "         [--noise-skip | --noise-only] [--noise-res N] [--noise-ref-spp N] [--noise-seeds N] [--noise-cache DIR]\n"
          "Lucent's path tracer at 1 and N threads beside the two-process control and raw Embree on the same ray\n"
          "mix, then the relative RMSE of the classic Cornell box at 16/64/256 spp (docs/rendering.md, Benchmark).\n");
      return 0;
    } else if (argv[i][0] == '-') {
      std::fprintf(stderr, "error: unknown option %s (see --help)\n", argv[i]);
      return 2;
    } else {
      scenePath = argv[i];
    }
  }
  if (!scenePath.empty() && !std::filesystem::exists(scenePath)) {
    std::fprintf(stderr, "error: no scene file %s\n", scenePath.c_str());
    return 2;
  }
  SceneDesc scene;
  std::string source;
  if (!scenePath.empty()) {
    scene = loadSceneFile(scenePath);
    source = scenePath.string();
  } else {
    scene = test::cornellBox(res, res, spp);
    source = "built-in Cornell box (tests/trace/SceneBuilders.h)";
  }
  scene.film = {res, res};
  scene.render.mode = RenderMode::Path;

  TraceScene::forcePacketWidth(packetWidth);
  if (child) {
    const Run r = renderOnce(scene, threads, spp);
    std::printf("seconds %.6f\n", r.seconds);
    return 0;
  }
  // The Embree-only yardstick alone at --threads, for a profile of it beside the one of --child:
  //   valgrind --tool=callgrind bench_pathtracer --embree-only --threads 1 --res 64 --embree-rays 65536
  //     --embree-seconds 0   (each kind traced once; Embree per kind: traceCamera1/16, traceBounce1, traceShadow1)
  if (embreeOnly) {
    const bench::EmbreeRates e = bench::measureEmbree(scene, threads, embreeSeconds, embreeRays);
    std::printf("recorded rays: camera %llu, bounce %llu, shadow %llu (per camera ray: %.3f bounce, %.3f shadow)\n",
                static_cast<unsigned long long>(e.cameraRays), static_cast<unsigned long long>(e.bounceRays),
                static_cast<unsigned long long>(e.shadowRays), double(e.bounceRays) / double(e.cameraRays),
                double(e.shadowRays) / double(e.cameraRays));
    std::printf("M rays/s at %d threads: camera rtcIntersect1 %.2f, camera rtcIntersect16 %.2f, bounce %.2f, shadow %.2f; "
                "as 16-packets: bounce %.2f, shadow %.2f\n",
                threads, e.camera1 * 1e-6, e.camera16 * 1e-6, e.bounce * 1e-6, e.shadow * 1e-6, e.bounce16 * 1e-6,
                e.shadow16 * 1e-6);
    return 0;
  }
  if (noise.only) {
    SceneDesc noisy = scene;
    noisy.render.threads = threads;
    return bench::printNoisePerSample(noisy, source, noise);
  }

  std::printf("# Lucent path tracer benchmark\n\nscene: %s, %dx%d, %d spp, max_depth %d, %d round%s\n", source.c_str(),
              res, res, spp, scene.render.max_depth, repeat, repeat == 1 ? "" : "s");
  std::printf("load average at start: %s\n", loadAverage().c_str());
  std::printf("ray packets: %d lanes%s\n", TraceScene(scene).packetWidth(),
              packetWidth ? " (--packet-width)" : " (the CPU's native width)");
  std::printf("rerun: %s\n\n", commandLine.c_str());
  std::fflush(stdout);

  // Each round measures Lucent and raw Embree on the same mix back to back, at 1 and N threads, and the
  // two-process control, so that the ratios of a round share the machine's state of that moment (on a
  // shared machine the load changes from minute to minute); the summary takes medians over rounds.
  const bench::EmbreeYardstick yardstick(scene, embreeRays);
  std::vector<std::string> childArgs = {"--child", "--threads", "1", "--res", std::to_string(res), "--spp",
                                        std::to_string(spp), "--packet-width", std::to_string(packetWidth)};
  childArgs.push_back(scenePath.empty() ? std::string("--builtin") : scenePath.string());
  struct Row {
    int threads;
    Run lucent;
    bench::EmbreeRates embree;
  };
  std::vector<Row> rows;
  std::vector<double> scaling, controlScaling, controlFree;
  std::printf("| round | threads | Lucent s | Lucent Mrays/s | rays/path (camera / bounce / shadow) | Embree mix Mrays/s: "
              "1-ray / camera packets / all packets | Lucent / Embree: 1-ray | camera packets | all packets | "
              "per CPU-s (1-ray) |\n|---:|---:|---:|---:|---|---|---:|---:|---:|---:|\n");
  const auto printRow = [&](int round, const Row& row) {
    const Run& r = row.lucent;
    const bench::EmbreeRates& e = row.embree;
    const double mix1 = e.mix(r.camera, r.bounce, r.shadow, false, false);
    const double mix16 = e.mix(r.camera, r.bounce, r.shadow, true, false);
    const double mixAll = e.mixPackets(r.camera, r.bounce, r.shadow, false);
    const double mixCpu = e.mix(r.camera, r.bounce, r.shadow, false, true);
    const double lucent = r.rays() / r.seconds, lucentCpu = r.rays() / r.cpu;
    std::printf("| %d | %d | %.3f | %.2f | %.2f (%.2f / %.2f / %.2f) | %.2f / %.2f / %.2f | %.1f %% | %.1f %% | %.1f %% | "
                "%.1f %% |\n",
                round, row.threads, r.seconds, lucent * 1e-6, r.rays() / r.paths, r.camera / r.paths, r.bounce / r.paths,
                r.shadow / r.paths, mix1 * 1e-6, mix16 * 1e-6, mixAll * 1e-6, 100 * lucent / mix1, 100 * lucent / mix16,
                100 * lucent / mixAll, 100 * lucentCpu / mixCpu);
    std::fflush(stdout);
  };
  std::vector<std::vector<double>> ratio(2), ratio16(2), ratioAll(2);
  for (int round = 1; round <= repeat; ++round) {
    for (int t : {1, threads}) {
      Row row{t, renderOnce(scene, t, spp), yardstick.measure(t, embreeSeconds)};
      printRow(round, row);
      const Run& r = row.lucent;
      const double lucent = r.rays() / r.seconds;
      const std::size_t k = t == 1 ? 0 : 1;
      ratio[k].push_back(lucent / row.embree.mix(r.camera, r.bounce, r.shadow, false, false));
      ratio16[k].push_back(lucent / row.embree.mix(r.camera, r.bounce, r.shadow, true, false));
      ratioAll[k].push_back(lucent / row.embree.mixPackets(r.camera, r.bounce, r.shadow, false));
      rows.push_back(row);
    }
    const Run& one = rows[rows.size() - 2].lucent;
    const Run& many = rows.back().lucent;
    scaling.push_back(one.seconds / many.seconds);
    const std::vector<double> c = twoProcessControl(childArgs);
    if (c.size() == 2) {
      const double mean = 0.5 * (c[0] + c[1]);
      controlFree.push_back(one.seconds / mean);
      controlScaling.push_back(mean / many.seconds);
    }
  }
  const auto median = [](std::vector<double> v) {
    if (v.empty()) return 0.0;
    std::sort(v.begin(), v.end());
    return v.size() % 2 ? v[v.size() / 2] : 0.5 * (v[v.size() / 2 - 1] + v[v.size() / 2]);
  };
  std::printf("\n## Summary (medians over %d round%s)\n\n", repeat, repeat == 1 ? "" : "s");
  std::printf("| threads | Lucent / Embree, 1-ray calls | camera as packets | all as 16-packets |\n|---:|---:|---:|---:|\n");
  for (std::size_t k = 0; k < 2; ++k)
    std::printf("| %d | %.1f %% | %.1f %% | %.1f %% |\n", k == 0 ? 1 : threads, 100 * median(ratio[k]),
                100 * median(ratio16[k]), 100 * median(ratioAll[k]));
  std::printf("\n%d threads vs 1 thread: %.2fx", threads, median(scaling));
  if (!controlFree.empty())
    std::printf("; control (two 1-thread processes at once): 1-thread time / their mean %.2f (1.00 = two free cores), "
                "%d threads vs their mean %.2fx\n",
                median(controlFree), threads, median(controlScaling));
  else
    std::printf("; control: could not run two child processes\n");
  std::printf("(M rays/s; Embree's ray sets: camera rays of every pixel in 4x4 packets, bounce and shadow rays of "
              "diffuse paths recorded on the same scene; 1-ray = rtcIntersect1/rtcOccluded1, the issue's yardstick)\n");
  std::fflush(stdout);

  // Relative RMSE of the classic Cornell box at 16/64/256 spp (issue 13, "noise per sample").
  if (!noise.skip) {
    SceneDesc noisy = scene;
    noisy.render.threads = threads;
    bench::printNoisePerSample(noisy, source, noise);
  }

  return 0;
}
