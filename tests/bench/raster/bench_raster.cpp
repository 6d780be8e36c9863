// Raster throughput: the benchmark sphere (1 M and 100 k triangles) at 1024x1024, depth test, Gouraud
// shading, MSAA 1 and 4, on 2 threads; the same mesh through Mesa llvmpipe (bench_osmesa) in the same
// run, and the ratio; the Cornell box at 512x512. Prints figures, asserts nothing.
// Usage: bench_raster [frames=7] [threads=2]
#include <tbb/task_arena.h>

#include <algorithm>
#include <chrono>
#include <ctime>
#include <cstdio>
#include <cstdlib>
#include <string>
#include <vector>

#include "BenchMesh.h"
#include "BenchScenes.h"
#include "renderer/geometry/Camera.h"
#include "renderer/raster/Rasterizer.h"

using namespace lucent;

namespace {

Plan rasterPlan() {
  Plan p;
  for (bool& e : p.enabled) e = true;
  p.enabled[int(Effect::Antialiasing)] = false;  // the same sample positions every frame, as GL
  p.mode = RenderMode::Raster;
  return p;
}

// CPU time of the whole process (all threads): less sensitive than wall time to other load on a shared
// machine (the benchmark reports both).
double cpuMs() {
  timespec ts{};
  clock_gettime(CLOCK_PROCESS_CPUTIME_ID, &ts);
  return ts.tv_sec * 1e3 + ts.tv_nsec * 1e-6;
}

struct Timing {
  double medianMs = 0, setupMs = 0, cpuMedianMs = 0;
  Counters counters;
};

Timing timeScene(const SceneDesc& scene, int frames, int threads) {
  Timing out;
  tbb::task_arena arena(threads);
  arena.execute([&] {
    const auto s0 = std::chrono::steady_clock::now();
    Camera camera(scene.camera, scene.film.width, scene.film.height);
    MaterialSet materials(scene);
    Rasterizer r(scene, camera, materials, rasterPlan());
    Film film(scene.film.width, scene.film.height);
    out.setupMs = std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - s0).count();
    StopToken stop;
    std::vector<double> ms, cpu;
    for (int f = 0; f < frames + 1; ++f) {
      Counters c;
      const double c0 = cpuMs();
      const auto t0 = std::chrono::steady_clock::now();
      r.renderPass(std::uint64_t(f), film, c, stop);
      const double dt = std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - t0).count();
      if (f > 0) ms.push_back(dt), cpu.push_back(cpuMs() - c0);  // frame 0 touches the buffers the first time
      if (f == 1) out.counters = c;
    }
    std::sort(ms.begin(), ms.end());
    std::sort(cpu.begin(), cpu.end());
    out.medianMs = ms[ms.size() / 2];
    out.cpuMedianMs = cpu[cpu.size() / 2];
  });
  return out;
}

double osmesaMs(std::size_t tris, int size, int msaa, int frames, int threads, double* cpu) {
#ifdef LUCENT_BENCH_OSMESA
  // snprintf rather than std::string concatenation (GCC 12 warns falsely on the latter, -Wrestrict).
  char cmd[1024];
  std::snprintf(cmd, sizeof cmd, "LP_NUM_THREADS=%d %s %zu %d %d %d 2>/dev/null", threads, LUCENT_BENCH_OSMESA, tris,
                size, msaa, frames);
  FILE* p = popen(cmd, "r");
  if (!p) return -1;
  char line[512] = {};
  double ms = -1;
  while (std::fgets(line, sizeof line, p)) {
    std::printf("    [osmesa] %s", line);
    std::sscanf(line, "llvmpipe_ms %lf cpu_ms %lf", &ms, cpu);
  }
  pclose(p);
  return ms;
#else
  (void)tris, (void)size, (void)msaa, (void)frames, (void)threads, (void)cpu;
  return -1;
#endif
}

}  // namespace

int main(int argc, char** argv) {
  const int frames = argc > 1 ? std::max(1, std::atoi(argv[1])) : 7;
  const int threads = argc > 2 ? std::max(1, std::atoi(argv[2])) : 2;
  std::printf("bench_raster: median of %d frames, %d threads\n", frames, threads);
  for (std::size_t tris : {std::size_t(1'000'000), std::size_t(100'000)}) {
    for (int msaa : {1, 4}) {
      const SceneDesc scene = sphereScene(tris, 1024, msaa);
      const Timing t = timeScene(scene, frames, threads);
      const double n = double(scene.triangleCount());
      double glCpu = -1;
      const double gl = osmesaMs(tris, 1024, msaa, frames, threads, &glCpu);
      std::printf(
          "sphere %7.0f tris 1024^2 msaa %2d gouraud: lucent %8.2f ms/frame (cpu %7.2f) %6.2f Mtris/s | llvmpipe %8.2f "
          "ms (cpu %7.2f) %6.2f Mtris/s | llvmpipe/lucent time ratio %.2f, cpu ratio %.2f  (fragments %llu, setup %.0f "
          "ms)\n",
          n, msaa, t.medianMs, t.cpuMedianMs, n / t.medianMs * 1e-3, gl, glCpu, gl > 0 ? n / gl * 1e-3 : 0.0,
          gl > 0 ? gl / t.medianMs : 0.0, glCpu > 0 ? glCpu / t.cpuMedianMs : 0.0,
          (unsigned long long)t.counters[Counters::fragments], t.setupMs);
      std::fflush(stdout);
    }
  }
  for (int msaa : {1, 4}) {
    const SceneDesc scene = cornellBox(msaa);
    const Timing t = timeScene(scene, frames, threads);
    std::printf(
        "cornell box 512^2 msaa %d phong + area light, PCSS shadow map: %.2f ms/frame (cpu %.2f; setup incl. "
        "shadow maps %.0f ms, lookups/frame %llu)\n",
        msaa, t.medianMs, t.cpuMedianMs, t.setupMs, (unsigned long long)t.counters[Counters::shadow_map_lookups]);
  }
  return 0;
}
