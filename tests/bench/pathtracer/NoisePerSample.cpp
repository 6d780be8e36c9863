#include "tests/bench/pathtracer/NoisePerSample.h"

#include <cmath>
#include <cstdio>
#include <cstring>
#include <fstream>
#include <memory>
#include <stdexcept>
#include <vector>

#include "renderer/image/Metrics.h"
#include "renderer/render/Render.h"
#include "renderer/scene/SceneParser.h"
#include "tests/bench/BenchCache.h"

namespace lucent::bench {

namespace fs = std::filesystem;

namespace {

// Cycles 3.4 on the classic box, 256x256, box filter, no clamping (issue 13).
constexpr int kSpp[3] = {16, 64, 256};
constexpr double kCycles[3] = {0.107, 0.048, 0.023};
constexpr std::uint64_t kRefSeeds[2] = {987654, 987655};

struct Halves {
  Image a, b;
  double seconds = 0;
};

bool load(const fs::path& file, Halves& h) {
  std::ifstream in(file, std::ios::binary);
  if (!in) return false;
  int w = 0, ht = 0;
  in.read(reinterpret_cast<char*>(&w), sizeof w);
  in.read(reinterpret_cast<char*>(&ht), sizeof ht);
  if (!in || w <= 0 || ht <= 0 || w > 8192 || ht > 8192) return false;
  for (Image* img : {&h.a, &h.b}) {
    *img = Image::make(w, ht);
    in.read(reinterpret_cast<char*>(img->rgb.data()), std::streamsize(img->rgb.size() * sizeof(float)));
  }
  in.read(reinterpret_cast<char*>(&h.seconds), sizeof h.seconds);
  return bool(in);
}

void save(const fs::path& file, const Halves& h) {
  fs::create_directories(file.parent_path());
  const fs::path tmp = file.string() + ".tmp";
  {
    std::ofstream out(tmp, std::ios::binary);
    out.write(reinterpret_cast<const char*>(&h.a.width), sizeof h.a.width);
    out.write(reinterpret_cast<const char*>(&h.a.height), sizeof h.a.height);
    for (const Image* img : {&h.a, &h.b})
      out.write(reinterpret_cast<const char*>(img->rgb.data()), std::streamsize(img->rgb.size() * sizeof(float)));
    out.write(reinterpret_cast<const char*>(&h.seconds), sizeof h.seconds);
  }
  fs::rename(tmp, file);
}

struct Run {
  Image image;
  double seconds = 0;
};

Run render(const SceneDesc& base, int spp, std::uint64_t seed) {
  auto s = std::make_shared<SceneDesc>(base);
  s->render.spp = spp;
  s->render.seed = seed;
  s->render.seconds.reset();
  s->render.target_error.reset();
  RenderSession session(s);
  StopToken stop;
  const RenderReport report = lucent::render(session, {}, stop);
  return {session.film().resolve(), report.seconds};
}

// CONTRACT §4's relative error of `a` against the mean of the halves, with the reference's own noise
// removed in quadrature per pixel: for independent halves A, B, E (A - B)^2 / 4 = var((A + B) / 2), so
// E (a - ref)^2 - (A - B)^2 / 4 = E (a - truth)^2 up to the reference's bias (none: same estimator).
double relativeError(const Image& a, const Halves& ref, bool removeRefNoise) {
  double sum = 0.0;
  for (std::size_t i = 0; i < a.rgb.size(); ++i) {
    const double r = 0.5 * (double(ref.a.rgb[i]) + ref.b.rgb[i]);
    const double d = double(a.rgb[i]) - r, h = 0.5 * (double(ref.a.rgb[i]) - ref.b.rgb[i]);
    sum += (d * d - (removeRefNoise ? h * h : 0.0)) / (r * r + 0.01);
  }
  return std::sqrt(std::max(0.0, sum / double(a.rgb.size())));
}

// The reference's own relative noise, from its halves: E (A - B)^2 / 4 = var(ref).
double referenceNoise(const Halves& ref) {
  double sum = 0.0;
  for (std::size_t i = 0; i < ref.a.rgb.size(); ++i) {
    const double r = 0.5 * (double(ref.a.rgb[i]) + ref.b.rgb[i]), h = 0.5 * (double(ref.a.rgb[i]) - ref.b.rgb[i]);
    sum += h * h / (r * r + 0.01);
  }
  return std::sqrt(sum / double(ref.a.rgb.size()));
}

}  // namespace

int NoiseOptions::parse(int argc, char** argv, int i) {
  const char* a = argv[i];
  if (std::strncmp(a, "--noise-", 8) != 0) return 0;
  if (!std::strcmp(a, "--noise-only")) return only = true, 1;
  if (!std::strcmp(a, "--noise-skip")) return skip = true, 1;
  if (i + 1 >= argc) throw std::runtime_error(std::string(a) + " needs a value");
  const char* v = argv[i + 1];
  auto positive = [&]() {
    const int n = std::atoi(v);
    if (n <= 0) throw std::runtime_error(std::string(a) + " needs a positive integer, got " + v);
    return n;
  };
  if (!std::strcmp(a, "--noise-res")) res = positive();
  else if (!std::strcmp(a, "--noise-ref-spp")) refSpp = std::max(2, positive());
  else if (!std::strcmp(a, "--noise-seeds")) seeds = positive();
  else if (!std::strcmp(a, "--noise-cache")) cache = v;
  else throw std::runtime_error(std::string("unknown option ") + a);
  return 2;
}

int printNoisePerSample(const SceneDesc& sceneIn, const std::string& source, const NoiseOptions& o) {
  SceneDesc scene = sceneIn;
  scene.film = {o.res, o.res};
  scene.render.mode = RenderMode::Path;
  const fs::path cacheDir = o.cache.empty() ? fs::path(LUCENT_BINARY_DIR) / "bench-cache" : o.cache;

  // The reference is a pure function of the scene, its settings, the size and spp: the cache key.
  const std::string content = fs::is_regular_file(source) ? readFile(source) : source;
  RenderSettings keySettings = scene.render;
  keySettings.threads = 0;
  const std::string key = "noise-v1|" + content + "|" + renderSettingsToJson(keySettings) + "|" + std::to_string(o.res) +
                          "|" + std::to_string(o.refSpp);
  char name[64];
  std::snprintf(name, sizeof name, "noise-ref-%016llx.bin", static_cast<unsigned long long>(fnv1a(key)));
  const fs::path file = cacheDir / name;

  std::printf("\n## Noise per sample (relative RMSE, CONTRACT §4, eps 0.01)\n\n");
  Halves ref;
  bool cached = load(file, ref) && ref.a.width == o.res && ref.a.height == o.res;
  if (!cached) {
    std::printf("rendering the reference: %dx%d, 2 x %d spp (seeds %llu, %llu) ...\n", o.res, o.res, o.refSpp / 2,
                static_cast<unsigned long long>(kRefSeeds[0]), static_cast<unsigned long long>(kRefSeeds[1]));
    std::fflush(stdout);
    Run a = render(scene, o.refSpp / 2, kRefSeeds[0]);
    Run b = render(scene, o.refSpp / 2, kRefSeeds[1]);
    ref.a = std::move(a.image);
    ref.b = std::move(b.image);
    ref.seconds = a.seconds + b.seconds;
    save(file, ref);
  }
  Image mean = ref.a;
  for (std::size_t i = 0; i < mean.rgb.size(); ++i) mean.rgb[i] = 0.5f * (ref.a.rgb[i] + ref.b.rgb[i]);
  const double refMean = meanValue(mean);
  const double halvesMean = meanValue(ref.a) / meanValue(ref.b) - 1.0;
  std::printf("scene: %s, %dx%d, max_depth %d, rr_depth %d, sampler %s, light sampling %s\n", source.c_str(), o.res,
              o.res, scene.render.max_depth, scene.render.rr_depth, std::string(samplerName(scene.render.sampler)).c_str(),
              std::string(lightStrategyName(scene.render.light_sampling)).c_str());
  std::printf("reference: %d spp as two independent halves, %.1f s%s (cache %s); its own noise %.4f; mean %.5f; "
              "the halves' means differ by %+.3f %%\n\n",
              o.refSpp, ref.seconds, cached ? ", cached" : "", file.string().c_str(), referenceNoise(ref), refMean,
              100.0 * halvesMean);
  std::printf("| spp | seconds | rel. RMSE (ref noise removed) | raw vs ref | mean vs ref | Cycles 3.4 | |\n");
  std::printf("|---:|---:|---:|---:|---:|---:|---|\n");
  for (int k = 0; k < 3; ++k) {
    double err = 0, raw = 0, bias = 0, seconds = 0;
    for (int s = 0; s < o.seeds; ++s) {
      const Run r = render(scene, kSpp[k], std::uint64_t(1 + s));
      err += relativeError(r.image, ref, true);
      raw += relativeError(r.image, ref, false);
      bias += meanValue(r.image) / refMean - 1.0;
      seconds += r.seconds;
    }
    err /= o.seeds, raw /= o.seeds, bias /= o.seeds, seconds /= o.seeds;
    std::printf("| %d | %.2f | %.4f | %.4f | %+.2f %% | %.3f | %s |\n", kSpp[k], seconds, err, raw, 100.0 * bias,
                kCycles[k], err <= kCycles[k] ? "ok" : "above");
    std::fflush(stdout);
  }
  std::printf("\n(mean of %d seeds per row; seconds are wall time of one render)\n", o.seeds);
  return 0;
}

}  // namespace lucent::bench
