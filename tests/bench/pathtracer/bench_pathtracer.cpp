// Path tracer benchmark (issue 2, "Speed"): the Cornell box at 256x256 on 2 threads. Prints paths/s,
// rays/s and the relative error reached at 16, 64 and 256 spp for the Owen-scrambled Sobol sampler and
// the independent sampler, against a reference rendered here at --ref-spp. Never asserts speed.
#include <sys/resource.h>

#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <filesystem>
#include <memory>
#include <string>

#include "renderer/core/Timer.h"
#include "renderer/image/Metrics.h"
#include "renderer/render/Render.h"
#include "renderer/scene/SceneParser.h"
#include "tests/bench/pathtracer/NoisePerSample.h"
#include "tests/trace/SceneBuilders.h"

using namespace lucent;

namespace {

// CPU seconds of this process (user + system): on a shared machine, wall-clock rates understate the
// renderer; paths per CPU-second times the thread count is what the same threads would do unshared.
double cpuSeconds() {
  rusage u{};
  getrusage(RUSAGE_SELF, &u);
  return double(u.ru_utime.tv_sec + u.ru_stime.tv_sec) + 1e-6 * double(u.ru_utime.tv_usec + u.ru_stime.tv_usec);
}

struct Result {
  double seconds = 0;
  double cpu = 0;
  RenderReport report;
  Image image;
  double ownError = 0;
};

Result run(const SceneDesc& base, int spp, SamplerType sampler, std::uint64_t seed) {
  auto s = std::make_shared<SceneDesc>(base);
  s->render.spp = spp;
  s->render.sampler = sampler;
  s->render.seed = seed;
  s->render.seconds.reset();
  s->render.target_error.reset();
  RenderSession session(s);
  StopToken stop;
  Result r;
  const double cpu0 = cpuSeconds();
  r.report = render(session, {}, stop);
  r.cpu = cpuSeconds() - cpu0;
  r.seconds = r.report.seconds;
  r.image = session.film().resolve();
  r.ownError = session.film().errorEstimate();
  return r;
}

std::string loadAverage() {
  double l[3] = {0, 0, 0};
  if (getloadavg(l, 3) != 3) return "unknown";
  char buf[64];
  std::snprintf(buf, sizeof buf, "%.2f %.2f %.2f", l[0], l[1], l[2]);
  return buf;
}

}  // namespace

int main(int argc, char** argv) {
  std::filesystem::path scenePath = std::filesystem::path(LUCENT_SOURCE_DIR) / "scenes" / "cornell.json";
  int threads = 2, refSpp = 2048, res = 256;
  bench::NoiseOptions noise;  // --noise-* (NoisePerSample.h)
  for (int i = 1; i < argc; ++i) {
    if (const int used = noise.parse(argc, argv, i)) i += used - 1;
    else if (!std::strcmp(argv[i], "--threads") && i + 1 < argc) threads = std::atoi(argv[++i]);
    else if (!std::strcmp(argv[i], "--ref-spp") && i + 1 < argc) refSpp = std::atoi(argv[++i]);
    else if (!std::strcmp(argv[i], "--res") && i + 1 < argc) res = std::atoi(argv[++i]);
    else if (!std::strcmp(argv[i], "--builtin")) scenePath.clear();  // the Cornell box of SceneBuilders.h
    else scenePath = argv[i];
  }
  SceneDesc scene;
  std::string source;
  if (!scenePath.empty() && std::filesystem::exists(scenePath)) {
    scene = loadSceneFile(scenePath);
    source = scenePath.string();
  } else {
    scene = test::cornellBox(res, res, 64);
    source = "built-in Cornell box (tests/trace/SceneBuilders.h)";
  }
  scene.film = {res, res};
  scene.render.threads = threads;
  scene.render.mode = RenderMode::Path;

  if (noise.only) return bench::printNoisePerSample(scene, source, noise);
  std::printf("# Lucent path tracer benchmark\n\nscene: %s, %dx%d, max_depth %d, %d threads\n", source.c_str(), res, res,
              scene.render.max_depth, threads);
  std::fflush(stdout);
  const Result ref = run(scene, refSpp, SamplerType::Sobol, 1000);
  std::printf("load average at start: %s\n", loadAverage().c_str());
  std::printf("reference: %d spp (seed 1000), %.1f s, its own error estimate %.4f\n\n", refSpp, ref.seconds, ref.ownError);
  std::printf("| sampler | spp | seconds | Mpaths/s | Mrays/s | rays/path | Mpaths/CPU-s | rel. error vs ref | own estimate |\n");
  std::printf("|---|---:|---:|---:|---:|---:|---:|---:|---:|\n");
  for (SamplerType sampler : {SamplerType::Sobol, SamplerType::Independent}) {
    for (int spp : {16, 64, 256}) {
      const Result r = run(scene, spp, sampler, 1);
      const Counters& c = r.report.counters;
      const double paths = double(c[Counters::samples]);
      const double rays = double(c[Counters::camera_rays] + c[Counters::shadow_rays] + c[Counters::bounce_rays]);
      // The reference has noise of its own; E|a - ref|^2 = err_a^2 + err_ref^2, so remove it in quadrature.
      const double raw = relativeRmse(r.image, ref.image);
      const double err = std::sqrt(std::max(0.0, raw * raw - ref.ownError * ref.ownError));
      std::printf("| %s | %d | %.3f | %.3f | %.3f | %.2f | %.3f | %.4f | %.4f |\n",
                  sampler == SamplerType::Sobol ? "owen-sobol" : "independent", spp, r.seconds, paths / r.seconds * 1e-6,
                  rays / r.seconds * 1e-6, rays / paths, paths / r.cpu * 1e-6, err, r.ownError);
      std::fflush(stdout);
    }
  }
  if (!noise.skip) bench::printNoisePerSample(scene, source, noise);
  return 0;
}
