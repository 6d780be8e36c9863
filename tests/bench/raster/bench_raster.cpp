// Raster throughput: the benchmark sphere (1 M and 100 k triangles) at 1024x1024, depth test, Gouraud
// shading, MSAA 1 and 4, on 2 threads; the same mesh through Mesa llvmpipe (bench_osmesa, with the fair
// malloc settings described there) in the same run, and the ratio; where a Lucent frame spends its time
// (geometry = clipping, setup and binning; raster+shade and resolve as CPU summed over the threads; the
// per-pass error estimate that a job runs after each pass); the Cornell box at 512x512. Medians of the
// frames after a warm-up frame. Prints figures, asserts nothing.
// Usage: bench_raster [frames=9] [threads=2] [triangles=all] [msaa=all] [llvmpipe=1]
//   (each case prints a hash of its image; LUCENT_BENCH_IMAGE=path writes the last case's raw floats)
//   (triangles 100000 or 1000000 and msaa 1 or 4 run that case only; llvmpipe 0 skips llvmpipe and the
//   Cornell box: for profiling one case, e.g. under valgrind --tool=callgrind.)
#include <tbb/task_arena.h>

#include <algorithm>
#include <chrono>
#include <ctime>
#include <cstdio>
#include <cstdlib>
#include <cstring>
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

double median(std::vector<double> v) {
  std::sort(v.begin(), v.end());
  return v.empty() ? 0.0 : v[v.size() / 2];
}

struct Timing {
  double medianMs = 0, setupMs = 0, cpuMedianMs = 0;
  RasterPassTimes stage;  // medians per stage
  double estimateMs = 0;  // Film::errorEstimate() after a pass, as Render.cpp runs it
  Counters counters;
  std::uint64_t imageHash = 0;  // FNV-1a of the resolved image's float bits: the same for any thread count
};

std::uint64_t hashImage(const Image& img) {
  std::uint64_t h = 1469598103934665603ull;
  for (float f : img.rgb) {
    std::uint32_t b;
    std::memcpy(&b, &f, sizeof b);
    for (int k = 0; k < 4; ++k) h = (h ^ ((b >> (8 * k)) & 0xffu)) * 1099511628211ull;
  }
  return h;
}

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
    std::vector<double> ms, cpu, vert, geo, tiles, rast, res, est;
    for (int f = 0; f < frames + 1; ++f) {
      Counters c;
      const double c0 = cpuMs();
      const auto t0 = std::chrono::steady_clock::now();
      r.renderPass(std::uint64_t(f), film, c, stop);
      const double dt = std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - t0).count();
      const double dc = cpuMs() - c0;
      const auto e0 = std::chrono::steady_clock::now();
      volatile double e = film.errorEstimate();
      (void)e;
      const double de = std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - e0).count();
      if (f == 0) continue;  // frame 0 touches the buffers the first time
      ms.push_back(dt), cpu.push_back(dc), est.push_back(de);
      const RasterPassTimes& st = r.lastPassTimes();
      vert.push_back(st.vertexMs), geo.push_back(st.geometryMs), tiles.push_back(st.tilesMs);
      rast.push_back(st.rasterCpuMs), res.push_back(st.resolveCpuMs);
      if (f == 1) out.counters = c;
    }
    out.medianMs = median(ms);
    out.cpuMedianMs = median(cpu);
    out.stage = {median(vert), median(geo), median(tiles), median(rast), median(res)};
    out.estimateMs = median(est);
    const Image img = film.resolve();
    out.imageHash = hashImage(img);
    // For comparing two builds' images: the resolved floats, raw (width x height x 3, row 0 at the top).
    if (const char* path = std::getenv("LUCENT_BENCH_IMAGE"))
      if (FILE* f = std::fopen(path, "wb")) {
        std::fwrite(img.rgb.data(), sizeof(float), img.rgb.size(), f);
        std::fclose(f);
      }
  });
  return out;
}

double osmesaMs(std::size_t tris, int size, int msaa, int frames, int threads, double* cpu) {
#ifdef LUCENT_BENCH_OSMESA
  // snprintf rather than std::string concatenation (GCC 12 warns falsely on the latter, -Wrestrict).
  char cmd[1024];
  // The fair malloc settings: see bench_osmesa.cpp (glibc would return llvmpipe's per-frame bin memory
  // to the kernel and fault it in again every frame, ~10 us a page on this VM).
  std::snprintf(cmd, sizeof cmd,
                "MALLOC_MMAP_THRESHOLD_=2000000000 MALLOC_TRIM_THRESHOLD_=4000000000 MALLOC_TOP_PAD_=268435456 "
                "LP_NUM_THREADS=%d %s %zu %d %d %d 2>/dev/null",
                threads, LUCENT_BENCH_OSMESA, tris, size, msaa, frames);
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
  const int frames = argc > 1 ? std::max(1, std::atoi(argv[1])) : 9;
  const int threads = argc > 2 ? std::max(1, std::atoi(argv[2])) : 2;
  const std::size_t onlyTris = argc > 3 ? std::strtoull(argv[3], nullptr, 10) : 0;
  const int onlyMsaa = argc > 4 ? std::atoi(argv[4]) : 0;
  const bool withGl = argc > 5 ? std::atoi(argv[5]) != 0 : true;
  std::printf("bench_raster: median of %d frames, %d threads\n", frames, threads);
  struct Row {
    double tris;
    int msaa;
    Timing t;
    double gl, glCpu;
  };
  std::vector<Row> rows;
  for (std::size_t tris : {std::size_t(1'000'000), std::size_t(100'000)}) {
    for (int msaa : {1, 4}) {
      if ((onlyTris && onlyTris != tris) || (onlyMsaa && onlyMsaa != msaa)) continue;
      const SceneDesc scene = sphereScene(tris, 1024, msaa);
      const Timing t = timeScene(scene, frames, threads);
      const double n = double(scene.triangleCount());
      double glCpu = -1;
      const double gl = withGl ? osmesaMs(tris, 1024, msaa, frames, threads, &glCpu) : -1.0;
      rows.push_back({n, msaa, t, gl, glCpu});
      const RasterPassTimes& s = t.stage;
      std::printf(
          "sphere %7.0f tris 1024^2 msaa %d gouraud: lucent %7.2f ms/frame (cpu %7.2f, cpu/threads %6.2f, wall/(cpu/threads) "
          "%.2f) | llvmpipe %7.2f ms (cpu %7.2f) | llvmpipe/lucent wall %.2f, cpu %.2f\n"
          "    lucent stages: geometry (clip, setup, binning) %.2f ms wall; tiles %.2f ms wall = raster+shade %.2f + "
          "resolve %.2f ms cpu; estimate %.2f ms; vertex %.2f ms once per job (setup %.0f ms); fragments %llu; image "
          "%016llx\n",
          n, msaa, t.medianMs, t.cpuMedianMs, t.cpuMedianMs / threads, t.medianMs / (t.cpuMedianMs / threads), gl, glCpu,
          gl > 0 ? gl / t.medianMs : 0.0, glCpu > 0 ? glCpu / t.cpuMedianMs : 0.0, s.geometryMs, s.tilesMs, s.rasterCpuMs,
          s.resolveCpuMs, t.estimateMs, s.vertexMs, t.setupMs, (unsigned long long)t.counters[Counters::fragments],
          (unsigned long long)t.imageHash);
      std::fflush(stdout);
    }
  }
  std::printf("\n| case | Lucent wall ms | Lucent CPU ms | llvmpipe wall ms | llvmpipe CPU ms | llvmpipe / Lucent wall | CPU |\n");
  std::printf("|---|---|---|---|---|---|---|\n");
  for (const Row& r : rows)
    std::printf("| %.0f k tris, MSAA %d | %.1f | %.1f | %.1f | %.1f | %.2f | %.2f |\n", r.tris * 1e-3, r.msaa, r.t.medianMs,
                r.t.cpuMedianMs, r.gl, r.glCpu, r.gl > 0 ? r.gl / r.t.medianMs : 0.0,
                r.glCpu > 0 ? r.glCpu / r.t.cpuMedianMs : 0.0);
  std::printf("\n| case | geometry (wall) | raster+shade (CPU) | resolve (CPU) | estimate (wall) | vertex, once per job (wall) |\n");
  std::printf("|---|---|---|---|---|---|\n");
  for (const Row& r : rows)
    std::printf("| %.0f k tris, MSAA %d | %.1f | %.1f | %.1f | %.1f | %.1f |\n", r.tris * 1e-3, r.msaa, r.t.stage.geometryMs,
                r.t.stage.rasterCpuMs, r.t.stage.resolveCpuMs, r.t.estimateMs, r.t.stage.vertexMs);
  std::printf("\n");
  for (int msaa : {1, 4}) {
    if (!withGl) break;
    const SceneDesc scene = cornellBox(msaa);
    const Timing t = timeScene(scene, frames, threads);
    std::printf(
        "cornell box 512^2 msaa %d phong + area light, PCSS shadow map: %.2f ms/frame (cpu %.2f; setup incl. "
        "shadow maps %.0f ms, lookups/frame %llu)\n",
        msaa, t.medianMs, t.cpuMedianMs, t.setupMs, (unsigned long long)t.counters[Counters::shadow_map_lookups]);
  }
  return 0;
}
