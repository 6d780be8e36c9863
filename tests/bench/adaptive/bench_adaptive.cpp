// Adaptive sampling against uniform sampling (issue 29 part 2), both against a high-spp reference:
//   * equal sample budget: adaptive to completion, then uniform at the same total samples (load-
//     independent: it compares what the samples buy, not how fast this machine runs at the moment);
//   * equal time: both with the same `seconds`, in alternating order, a median over rounds.
// Prints relMSE (CONTRACT §4's relative measure squared, the reference's own share removed), the image
// mean against the reference's, relMSE by brightness quartile of the reference (noise must not stay in
// the dark), and writes PNGs: the images, the per-pixel spp map and the per-pixel error maps.
//
//   build/bin/bench_adaptive [--scene scenes/materials.json] [--size N] [--threshold 0.01] [--max-spp 4096]
//                            [--ref-spp 8192] [--seconds S] [--rounds 3] [--threads 0] [--mode spp|time|both]
//                            [--out DIR] [--cache DIR]
//
// --size: the larger film side (0: the scene's own). References are cached under --cache (default
// <build>/adaptive-cache), keyed by the scene text, size and reference settings.
#include <time.h>

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <memory>
#include <string>
#include <vector>

#include "renderer/core/Timer.h"
#include "renderer/image/ImageIO.h"
#include "renderer/image/Metrics.h"
#include "renderer/render/Render.h"
#include "renderer/scene/SceneParser.h"
#include "tests/bench/BenchCache.h"

using namespace lucent;
namespace fs = std::filesystem;

namespace {

struct Options {
  fs::path scene = fs::path(LUCENT_SOURCE_DIR) / "scenes" / "materials.json";
  int size = 0;
  double threshold = 0.01;
  int maxSpp = 4096;
  int minSpp = 0;  // 0: derived from the threshold (as Cycles)
  int refSpp = 8192;
  double seconds = 0;  // equal-time budget; 0: the adaptive render's time at equal spp
  int rounds = 3;
  int threads = 0;
  std::string mode = "both";
  fs::path out = "adaptive-bench";
  fs::path cache = fs::path(LUCENT_BINARY_DIR) / "adaptive-cache";
};

[[noreturn]] void usage() {
  std::fprintf(stderr,
               "usage: bench_adaptive [--scene F] [--size N] [--threshold T] [--max-spp N] [--min-spp N] [--ref-spp N] [--seconds S]\n"
               "                      [--rounds K] [--threads N] [--mode spp|time|both] [--out DIR] [--cache DIR]\n");
  std::exit(2);
}

Options parseArgs(int argc, char** argv) {
  Options o;
  for (int i = 1; i < argc; ++i) {
    const std::string a = argv[i];
    auto next = [&]() -> std::string {
      if (i + 1 >= argc) usage();
      return argv[++i];
    };
    if (a == "--scene") o.scene = next();
    else if (a == "--size") o.size = std::atoi(next().c_str());
    else if (a == "--threshold") o.threshold = std::atof(next().c_str());
    else if (a == "--max-spp") o.maxSpp = std::atoi(next().c_str());
    else if (a == "--min-spp") o.minSpp = std::atoi(next().c_str());
    else if (a == "--ref-spp") o.refSpp = std::atoi(next().c_str());
    else if (a == "--seconds") o.seconds = std::atof(next().c_str());
    else if (a == "--rounds") o.rounds = std::max(1, std::atoi(next().c_str()));
    else if (a == "--threads") o.threads = std::atoi(next().c_str());
    else if (a == "--mode") o.mode = next();
    else if (a == "--out") o.out = next();
    else if (a == "--cache") o.cache = next();
    else usage();
  }
  if (o.mode != "spp" && o.mode != "time" && o.mode != "both") usage();
  return o;
}

SceneDesc baseScene(const Options& o) {
  SceneDesc s = loadSceneFile(o.scene);
  if (o.size > 0) {
    const double k = double(o.size) / double(std::max(s.film.width, s.film.height));
    s.film.width = std::max(1, int(std::lround(s.film.width * k)));
    s.film.height = std::max(1, int(std::lround(s.film.height * k)));
  }
  s.render.seconds.reset();
  s.render.target_error.reset();
  s.render.adaptive.reset();
  s.render.threads = o.threads;
  return s;
}

struct Result {
  Image image;
  std::vector<std::uint32_t> spp;  // per pixel
  double seconds = 0;
  double cpuSeconds = 0;     // of the whole process while it rendered (both threads)
  double raysPerSample = 0;  // camera + bounce + shadow rays: what a sample costs
  double meanSpp = 0;
  double converged = 0;
  std::uint64_t maxSpp = 0;
  double estimate = 0;  // the film's own error estimate
  std::string stop;
};

double processCpuSeconds() {
  timespec t{};
  clock_gettime(CLOCK_PROCESS_CPUTIME_ID, &t);
  return double(t.tv_sec) + 1e-9 * double(t.tv_nsec);
}

Result run(const SceneDesc& scene) {
  auto s = std::make_shared<SceneDesc>(scene);
  RenderSession session(s);
  StopToken stop;
  const double cpu0 = processCpuSeconds();
  const RenderReport rep = render(session, {}, stop);
  Result r;
  r.cpuSeconds = processCpuSeconds() - cpu0;
  const Counters& c = rep.counters;
  r.raysPerSample = double(c[Counters::camera_rays] + c[Counters::bounce_rays] + c[Counters::shadow_rays]) /
                    double(std::max<std::uint64_t>(1, c[Counters::samples]));
  const Film& f = session.film();
  r.image = f.resolve();
  r.spp.resize(std::size_t(f.width()) * std::size_t(f.height()));
  for (int y = 0; y < f.height(); ++y)
    for (int x = 0; x < f.width(); ++x) r.spp[std::size_t(y) * f.width() + x] = std::uint32_t(f.pixel(x, y).n);
  r.seconds = rep.seconds;
  r.meanSpp = double(f.totalSamples()) / double(r.spp.size());
  r.converged = double(f.convergedPixels()) / double(r.spp.size());
  r.maxSpp = rep.spp;
  r.estimate = f.errorEstimate();
  r.stop = rep.stop_reason;
  return r;
}

struct Reference {
  Image image;
  double ownError = 0;
};

Reference reference(const Options& o, const SceneDesc& base) {
  SceneDesc s = base;
  s.render.spp = o.refSpp;
  s.render.seed = 0x5eed0001;  // independent of the compared renders' seed
  const std::string key = bench::readFile(o.scene) + "|" + renderSettingsToJson(s.render) + "|" +
                          std::to_string(s.film.width) + "x" + std::to_string(s.film.height) + "|v1";
  char name[64];
  std::snprintf(name, sizeof name, "ref-%016llx.bin", static_cast<unsigned long long>(bench::fnv1a(key)));
  const fs::path file = o.cache / name;
  Reference ref;
  const std::string cached = bench::readFile(file);
  const std::size_t floats = 3 * std::size_t(s.film.width) * std::size_t(s.film.height);
  if (cached.size() == sizeof(double) + floats * sizeof(float)) {
    std::memcpy(&ref.ownError, cached.data(), sizeof(double));
    ref.image = Image::make(s.film.width, s.film.height);
    std::memcpy(ref.image.rgb.data(), cached.data() + sizeof(double), floats * sizeof(float));
    std::printf("reference: %d spp, cached (%s), own error %.5f\n", o.refSpp, file.c_str(), ref.ownError);
    return ref;
  }
  std::printf("reference: rendering %dx%d at %d spp ...\n", s.film.width, s.film.height, o.refSpp);
  std::fflush(stdout);
  const Result r = run(s);
  ref.image = r.image;
  ref.ownError = r.estimate;
  fs::create_directories(o.cache);
  std::ofstream out(file, std::ios::binary | std::ios::trunc);
  out.write(reinterpret_cast<const char*>(&ref.ownError), sizeof(double));
  out.write(reinterpret_cast<const char*>(ref.image.rgb.data()), std::streamsize(floats * sizeof(float)));
  std::printf("reference: %.1f s, own error %.5f\n", r.seconds, ref.ownError);
  return ref;
}

// relMSE against the reference with its own share removed (E[(a - r)^2] = var(a) + var(r)).
double relMse(const Image& a, const Reference& ref) {
  const double e = relativeRmse(a, ref.image);
  return std::max(0.0, e * e - ref.ownError * ref.ownError);
}

// relMSE over the pixels of each brightness quartile of the reference (luminance-sorted): whether noise
// is left in the dark.
std::vector<double> quartileRelMse(const Image& a, const Reference& ref) {
  const std::size_t n = ref.image.pixelCount();
  std::vector<std::pair<float, std::size_t>> order(n);
  for (std::size_t i = 0; i < n; ++i) {
    const float* p = &ref.image.rgb[3 * i];
    order[i] = {0.2126f * p[0] + 0.7152f * p[1] + 0.0722f * p[2], i};
  }
  std::sort(order.begin(), order.end());
  std::vector<double> q(4, 0.0);
  for (int k = 0; k < 4; ++k) {
    const std::size_t b = n * std::size_t(k) / 4, e = n * std::size_t(k + 1) / 4;
    double acc = 0;
    for (std::size_t j = b; j < e; ++j)
      for (int c = 0; c < 3; ++c) {
        const std::size_t i = 3 * order[j].second + std::size_t(c);
        const double d = double(a.rgb[i]) - double(ref.image.rgb[i]);
        acc += d * d / (double(ref.image.rgb[i]) * double(ref.image.rgb[i]) + 0.01);
      }
    q[std::size_t(k)] = acc / (3.0 * double(std::max<std::size_t>(1, e - b)));
  }
  return q;
}

double relMean(const Image& a, const Reference& ref) { return meanValue(a) / meanValue(ref.image) - 1.0; }

// A heat colour for t in [0, 1]: black, blue, magenta, orange, yellow, white.
Color heat(double t) {
  static const Color stops[] = {{0, 0, 0}, {0.1f, 0.1f, 0.6f}, {0.7f, 0.1f, 0.6f}, {1, 0.5f, 0}, {1, 1, 0.2f}, {1, 1, 1}};
  t = std::clamp(t, 0.0, 1.0) * 5.0;
  const int i = std::min(4, int(t));
  const float f = float(t - i);
  return stops[i] * (1.f - f) + stops[i + 1] * f;
}

// Per-pixel spp on a log scale from min to max spp.
void writeSppMap(const fs::path& file, const Result& r, int w, int h) {
  Image img = Image::make(w, h);
  std::uint32_t lo = ~0u, hi = 0;
  for (std::uint32_t n : r.spp) lo = std::min(lo, n), hi = std::max(hi, n);
  const double span = std::log(double(std::max(hi, lo + 1))) - std::log(double(std::max(1u, lo)));
  for (int y = 0; y < h; ++y)
    for (int x = 0; x < w; ++x) {
      const std::uint32_t n = r.spp[std::size_t(y) * w + x];
      img.set(x, y, heat((std::log(double(std::max(1u, n))) - std::log(double(std::max(1u, lo)))) / std::max(1e-9, span)));
    }
  writeImageAtomic(file, img);
  std::printf("  wrote %s (spp %u black .. %u white, log scale)\n", file.c_str(), lo, hi);
}

// Per-pixel relative squared error, on a log scale shared by the images compared.
void writeErrorMap(const fs::path& file, const Image& a, const Reference& ref) {
  Image img = Image::make(a.width, a.height);
  for (int y = 0; y < a.height; ++y)
    for (int x = 0; x < a.width; ++x) {
      const Color p = a.at(x, y), q = ref.image.at(x, y);
      double e = 0;
      for (int c = 0; c < 3; ++c) e += double((p[c] - q[c]) * (p[c] - q[c])) / (double(q[c]) * q[c] + 0.01) / 3.0;
      img.set(x, y, heat((std::log10(std::max(e, 1e-6)) + 6.0) / 6.0));  // 1e-6 .. 1
    }
  writeImageAtomic(file, img);
}

// Images tone-mapped for viewing side by side: a grid of `columns` tiles, each scaled up by an integer
// factor (nearest) so that the grid is at least ~1200 pixels wide.
void writeMontage(const fs::path& file, const std::vector<const Image*>& tiles, int columns) {
  const int w = tiles[0]->width, h = tiles[0]->height;
  const int k = std::max(1, 1200 / (columns * w));
  const int rows = int((tiles.size() + std::size_t(columns) - 1) / std::size_t(columns));
  const int gap = 4;
  Image out = Image::make(columns * (w * k + gap), rows * (h * k + gap));
  for (std::size_t t = 0; t < tiles.size(); ++t) {
    const int ox = int(t % std::size_t(columns)) * (w * k + gap), oy = int(t / std::size_t(columns)) * (h * k + gap);
    for (int y = 0; y < h * k; ++y)
      for (int x = 0; x < w * k; ++x) out.set(ox + x, oy + y, tiles[t]->at(x / k, y / k));
  }
  writeImageAtomic(file, out);
  std::printf("  wrote %s\n", file.c_str());
}

Image readBack(const fs::path& file) { return readImage(file); }

double median(std::vector<double> v) {
  std::sort(v.begin(), v.end());
  const std::size_t n = v.size();
  return n % 2 ? v[n / 2] : 0.5 * (v[n / 2 - 1] + v[n / 2]);
}

void printRow(const char* name, const Result& r, const Reference& ref) {
  const std::vector<double> q = quartileRelMse(r.image, ref);
  std::printf("  %-9s relMSE %.3e  mean %+.3f%%  spp mean %7.1f max %5llu  converged %5.1f%%  %6.2f s (cpu %.2f s)"
              "  rays/sample %.2f  estimate %.4f  (%s)\n",
              name, relMse(r.image, ref), 100.0 * relMean(r.image, ref), r.meanSpp,
              static_cast<unsigned long long>(r.maxSpp), 100.0 * r.converged, r.seconds, r.cpuSeconds, r.raysPerSample,
              r.estimate, r.stop.c_str());
  std::printf("  %-9s relMSE by brightness quartile (dark .. bright): %.3e %.3e %.3e %.3e\n", "", q[0], q[1], q[2], q[3]);
}

}  // namespace

int main(int argc, char** argv) {
  const Options o = parseArgs(argc, argv);
  const SceneDesc base = baseScene(o);
  const int w = base.film.width, h = base.film.height;
  std::printf("scene %s at %dx%d, threshold %g, max spp %d, threads %d\n", o.scene.c_str(), w, h, o.threshold,
              o.maxSpp, resolveThreadCount(o.threads));
  fs::create_directories(o.out);
  const Reference ref = reference(o, base);
  writeImageAtomic(o.out / "reference.png", ref.image);

  SceneDesc adaptive = base;
  adaptive.render.spp = o.maxSpp;
  adaptive.render.adaptive = AdaptiveSettings{o.threshold, o.minSpp};
  double adaptiveSeconds = o.seconds;

  if (o.mode != "time") {
    std::printf("\nequal sample budget (adaptive to completion, then uniform at its mean spp):\n");
    const Result a = run(adaptive);
    SceneDesc uniform = base;
    const double budget = a.meanSpp;
    uniform.render.spp = std::max(1, int(std::lround(budget)));
    const Result u = run(uniform);
    printRow("adaptive", a, ref);
    printRow("uniform", u, ref);
    // relMSE ~ 1 / spp near here: the uniform figure at exactly the adaptive budget.
    const double uAtBudget = relMse(u.image, ref) * double(uniform.render.spp) / budget;
    std::printf("  relMSE uniform / adaptive at equal samples: %.2fx (uniform scaled to %.2f spp: %.2fx)\n",
                relMse(u.image, ref) / relMse(a.image, ref), budget, uAtBudget / relMse(a.image, ref));
    writeImageAtomic(o.out / "adaptive_equal_spp.png", a.image);
    writeImageAtomic(o.out / "uniform_equal_spp.png", u.image);
    writeSppMap(o.out / "spp_map.png", a, w, h);
    writeErrorMap(o.out / "error_adaptive_equal_spp.png", a.image, ref);
    writeErrorMap(o.out / "error_uniform_equal_spp.png", u.image, ref);
    std::printf("  wrote %s/{adaptive,uniform}_equal_spp.png, error_*_equal_spp.png (relative squared error, log 1e-6 .. 1)\n",
                o.out.c_str());
    // reference, adaptive, uniform / spp map, adaptive's error, uniform's error (the maps as written, sRGB)
    const Image sppMap = readBack(o.out / "spp_map.png"), errA = readBack(o.out / "error_adaptive_equal_spp.png"),
                errU = readBack(o.out / "error_uniform_equal_spp.png");
    writeMontage(o.out / "montage_equal_spp.png", {&ref.image, &a.image, &u.image, &sppMap, &errA, &errU}, 3);
    if (!(adaptiveSeconds > 0)) adaptiveSeconds = a.seconds;
  }

  if (o.mode != "spp") {
    if (!(adaptiveSeconds > 0)) adaptiveSeconds = 10;
    std::printf("\nequal time: %.2f s each, %d rounds in alternating order (medians; the machine is shared: see the "
                "equal-budget figures for what is independent of load):\n",
                adaptiveSeconds, o.rounds);
    SceneDesc at = adaptive, ut = base;
    at.render.seconds = adaptiveSeconds;
    ut.render.seconds = adaptiveSeconds;
    // Limits far above what the time allows: the seconds decide.
    at.render.spp = std::max(o.maxSpp, 1 << 20);
    ut.render.spp = 1 << 20;
    std::vector<double> ratio, ma, mu, ea, eu;
    Result lastA, lastU;
    for (int k = 0; k < o.rounds; ++k) {
      Result a, u;
      if (k % 2 == 0) a = run(at), u = run(ut);
      else u = run(ut), a = run(at);
      const double ra = relMse(a.image, ref), ru = relMse(u.image, ref);
      std::printf(" round %d:\n", k + 1);
      printRow("adaptive", a, ref);
      printRow("uniform", u, ref);
      std::printf("  relMSE uniform / adaptive: %.2fx\n", ru / ra);
      if (a.stop == "converged")
        std::printf("  note: adaptive converged after %.2f s of %.2f: not an equal-time comparison (lower the "
                    "threshold)\n", a.seconds, adaptiveSeconds);
      ratio.push_back(ru / ra);
      ma.push_back(relMean(a.image, ref));
      mu.push_back(relMean(u.image, ref));
      ea.push_back(ra);
      eu.push_back(ru);
      lastA = std::move(a);
      lastU = std::move(u);
    }
    std::printf("  median relMSE: adaptive %.3e, uniform %.3e; median ratio uniform / adaptive %.2fx; mean vs reference: "
                "adaptive %+.3f%%, uniform %+.3f%%\n",
                median(ea), median(eu), median(ratio), 100.0 * median(ma), 100.0 * median(mu));
    writeImageAtomic(o.out / "adaptive_equal_time.png", lastA.image);
    writeImageAtomic(o.out / "uniform_equal_time.png", lastU.image);
    writeSppMap(o.out / "spp_map_equal_time.png", lastA, w, h);
  }
  return 0;
}
