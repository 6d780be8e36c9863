// The denoiser against references (issue 29): for each scene and spp, the raw image's, the preview
// filter's and NFOR's true relative error (CONTRACT §4 measure) against a high-spp reference of an
// independent seed, overall and on the textured regions, beside their own estimates; the means; the
// denoisers' time per megapixel; PNGs of every image for looking at.
//
//   build/bin/bench_denoise [--scene PATH]... [--spp 16,64] [--ref-spp 4096] [--out DIR] [--cache DIR]
//                           [--threads N] [--size N] [--repeat N]
//
// Defaults: scenes/cornell.json (the classic Cornell box), scenes/materials.json, scenes/textured.json
// at their own sizes; references cached under <build>/bench-cache keyed by scene text, size and spp.
#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <ctime>
#include <filesystem>
#include <fstream>
#include <memory>
#include <sstream>
#include <string>
#include <vector>

#include "renderer/core/Timer.h"
#include "renderer/denoise/Denoiser.h"
#include "renderer/image/ImageIO.h"
#include "renderer/image/Metrics.h"
#include "renderer/render/Render.h"
#include "renderer/scene/SceneParser.h"
#include "tests/bench/BenchCache.h"

using namespace lucent;
namespace fs = std::filesystem;

namespace {

struct Options {
  std::vector<fs::path> scenes;
  std::vector<int> spps{16, 64};
  int refSpp = 4096;
  fs::path out = fs::path(LUCENT_BINARY_DIR) / "bench-denoise";
  fs::path cache = fs::path(LUCENT_BINARY_DIR) / "bench-cache";
  int threads = 0;
  int size = 0;  // 0: the scene's own
  int repeat = 3;
};

std::vector<int> parseList(const char* s) {
  std::vector<int> v;
  std::stringstream ss(s);
  std::string item;
  while (std::getline(ss, item, ',')) v.push_back(std::atoi(item.c_str()));
  return v;
}

SceneDesc loadScene(const fs::path& path, int size, int threads) {
  SceneDesc s = loadSceneFile(path);
  if (size > 0) {
    const double scale = double(size) / double(std::max(s.film.width, s.film.height));
    s.film.width = std::max(1, int(std::lround(s.film.width * scale)));
    s.film.height = std::max(1, int(std::lround(s.film.height * scale)));
  }
  s.render.seconds.reset();
  s.render.target_error.reset();
  s.render.threads = threads;
  return s;
}

// The reference: ref-spp samples of seed 1000 + the scene's (independent of the measured renders).
Image reference(const fs::path& path, const SceneDesc& base, const Options& o) {
  SceneDesc s = base;
  s.render.spp = o.refSpp;
  s.render.seed = base.render.seed + 1000;
  s.render.denoise = false;
  const std::string key = bench::readFile(path) + "|" + std::to_string(s.film.width) + "x" +
                          std::to_string(s.film.height) + "|" + std::to_string(o.refSpp) + "|denoise-ref-v1";
  char name[64];
  std::snprintf(name, sizeof name, "denoise-ref-%016llx.exr", static_cast<unsigned long long>(bench::fnv1a(key)));
  const fs::path file = o.cache / name;
  if (fs::exists(file)) return readImage(file);
  std::fprintf(stderr, "bench_denoise: rendering the %d-spp reference of %s (%dx%d)...\n", o.refSpp,
               path.filename().c_str(), s.film.width, s.film.height);
  RenderSession session(std::make_shared<const SceneDesc>(s));
  StopToken stop;
  render(session, {}, stop);
  Image img = session.film().resolve();
  fs::create_directories(o.cache);
  writeImageAtomic(file, img);
  return img;
}

// The film of `spp` samples with features (seed of the scene), cached like the references: the
// denoisers are what is measured, not the render.
Film denoisingFilm(const fs::path& path, const SceneDesc& base, int spp, const Options& o) {
  SceneDesc s = base;
  s.render.spp = spp;
  s.render.denoise = true;
  const std::string key = bench::readFile(path) + "|" + std::to_string(s.film.width) + "x" +
                          std::to_string(s.film.height) + "|" + std::to_string(spp) + "|denoise-film-v1";
  char name[64];
  std::snprintf(name, sizeof name, "denoise-film-%016llx.film", static_cast<unsigned long long>(bench::fnv1a(key)));
  const fs::path file = o.cache / name;
  if (fs::exists(file)) return Film::deserialize(bench::readFile(file));
  RenderSession session(std::make_shared<const SceneDesc>(s));
  StopToken stop;
  render(session, {}, stop);
  fs::create_directories(o.cache);
  const std::string bytes = session.film().serialize();
  std::ofstream(file, std::ios::binary).write(bytes.data(), std::streamsize(bytes.size()));
  return session.film();
}

// Pixels where the reference albedo varies (texture detail and edges of textured surfaces): the 3x3
// range of the albedo feature above 0.1. From the high-spp film's features.
std::vector<char> textureMask(const Film& film) {
  const int w = film.width(), h = film.height();
  std::vector<float> lum(std::size_t(w) * std::size_t(h));
  for (int y = 0; y < h; ++y)
    for (int x = 0; x < w; ++x) {
      const Film::FeaturePixel f = film.featurePixel(x, y);
      const float n = float(std::max<std::uint64_t>(1, film.pixel(x, y).n));
      lum[std::size_t(y) * w + x] = (f.sum[0] + f.sum[1] + f.sum[2]) / (3.f * n);
    }
  std::vector<char> mask(lum.size(), 0);
  for (int y = 0; y < h; ++y)
    for (int x = 0; x < w; ++x) {
      float lo = 1e30f, hi = -1e30f;
      for (int dy = -1; dy <= 1; ++dy)
        for (int dx = -1; dx <= 1; ++dx) {
          const int xx = std::clamp(x + dx, 0, w - 1), yy = std::clamp(y + dy, 0, h - 1);
          lo = std::min(lo, lum[std::size_t(yy) * w + xx]), hi = std::max(hi, lum[std::size_t(yy) * w + xx]);
        }
      mask[std::size_t(y) * w + x] = hi - lo > 0.1f;
    }
  return mask;
}

double relErr(const Image& a, const Image& ref, const std::vector<char>* mask = nullptr) {
  double acc = 0;
  std::size_t n = 0;
  for (std::size_t i = 0; i < a.pixelCount(); ++i) {
    if (mask && !(*mask)[i]) continue;
    for (int c = 0; c < 3; ++c) {
      const double d = a.rgb[3 * i + c] - ref.rgb[3 * i + c], r = ref.rgb[3 * i + c];
      acc += d * d / (r * r + 0.01);
    }
    n += 3;
  }
  return n ? std::sqrt(acc / double(n)) : 0.0;
}

void writePng(const fs::path& dir, const std::string& name, const Image& img) {
  fs::create_directories(dir);
  writeImageAtomic(dir / (name + ".png"), img);
}

}  // namespace

int main(int argc, char** argv) {
  Options o;
  for (int i = 1; i < argc; ++i) {
    auto next = [&]() -> const char* {
      if (i + 1 >= argc) {
        std::fprintf(stderr, "bench_denoise: %s needs a value\n", argv[i]);
        std::exit(2);
      }
      return argv[++i];
    };
    if (!std::strcmp(argv[i], "--scene")) o.scenes.emplace_back(next());
    else if (!std::strcmp(argv[i], "--spp")) o.spps = parseList(next());
    else if (!std::strcmp(argv[i], "--ref-spp")) o.refSpp = std::atoi(next());
    else if (!std::strcmp(argv[i], "--out")) o.out = next();
    else if (!std::strcmp(argv[i], "--cache")) o.cache = next();
    else if (!std::strcmp(argv[i], "--threads")) o.threads = std::atoi(next());
    else if (!std::strcmp(argv[i], "--size")) o.size = std::atoi(next());
    else if (!std::strcmp(argv[i], "--repeat")) o.repeat = std::atoi(next());
    else {
      std::fprintf(stderr, "usage: bench_denoise [--scene PATH]... [--spp 16,64] [--ref-spp N] [--out DIR] [--cache DIR] [--threads N] [--size N] [--repeat N]\n");
      return 2;
    }
  }
  if (o.scenes.empty())
    for (const char* s : {"cornell.json", "materials.json", "textured.json"}) o.scenes.push_back(fs::path(LUCENT_SOURCE_DIR) / "scenes" / s);

  std::printf("| scene | spp | raw error | preview | NFOR | NFOR / raw | raw est. / true | preview est. / true | NFOR est. / true | texture raw | texture NFOR | mean raw | mean NFOR | NFOR s/Mpx | NFOR CPU s/Mpx | preview s/Mpx | preview CPU s/Mpx |\n");
  std::printf("|---|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|\n");
  for (const fs::path& path : o.scenes) {
    const SceneDesc base = loadScene(path, o.size, o.threads);
    const Image ref = reference(path, base, o);
    const double refMean = meanValue(ref);
    // The texture mask from a 256-spp film's features.
    const std::vector<char> mask = textureMask(denoisingFilm(path, base, 256, o));
    const std::size_t maskCount = std::size_t(std::count(mask.begin(), mask.end(), 1));
    const std::string stem = path.stem().string();
    writePng(o.out, stem + "-reference", ref);
    for (int spp : o.spps) {
      const Film film = denoisingFilm(path, base, spp, o);
      const Image raw = film.resolve();
      Denoiser dn(o.threads);
      Image nfor, preview;
      // Wall seconds, and CPU seconds of the process (all its threads): on a shared machine the CPU
      // time over the cores used is what a quiet machine's wall time would be.
      double nforEst = 0, prevEst = 0, nforSec = 1e30, prevSec = 1e30, nforCpu = 1e30, prevCpu = 1e30;
      for (int r = 0; r < std::max(1, o.repeat); ++r) {
        Timer t;
        std::clock_t c = std::clock();
        nforEst = dn.denoise(film, nfor);
        nforSec = std::min(nforSec, t.seconds());
        nforCpu = std::min(nforCpu, double(std::clock() - c) / CLOCKS_PER_SEC);
        Timer t2;
        c = std::clock();
        prevEst = dn.preview(film, preview);
        prevSec = std::min(prevSec, t2.seconds());
        prevCpu = std::min(prevCpu, double(std::clock() - c) / CLOCKS_PER_SEC);
      }
      const double mpx = double(film.width()) * film.height() * 1e-6;
      if (countNonFinite(preview) || countNonFinite(nfor))
        std::fprintf(stderr, "bench_denoise: non-finite pixels: preview %zu, nfor %zu\n", countNonFinite(preview), countNonFinite(nfor));
      const double eRaw = relErr(raw, ref), eNfor = relErr(nfor, ref), ePrev = relErr(preview, ref);
      std::printf("| %s | %d | %.4f | %.4f | %.4f | %.2f | %.2f | %.2f | %.2f | %.4f | %.4f | %+.2f%% | %+.2f%% | %.2f | %.2f | %.3f | %.3f |\n",
                  stem.c_str(), spp, eRaw, ePrev, eNfor, eNfor / eRaw, film.errorEstimate() / eRaw, prevEst / ePrev, nforEst / eNfor,
                  maskCount ? relErr(raw, ref, &mask) : 0.0, maskCount ? relErr(nfor, ref, &mask) : 0.0,
                  100.0 * (meanValue(raw) / refMean - 1.0), 100.0 * (meanValue(nfor) / refMean - 1.0), nforSec / mpx,
                  nforCpu / mpx, prevSec / mpx, prevCpu / mpx);
      std::fflush(stdout);
      const std::string tag = stem + "-" + std::to_string(spp);
      writePng(o.out, tag + "-raw", raw);
      writePng(o.out, tag + "-nfor", nfor);
      writePng(o.out, tag + "-preview", preview);
    }
  }
  return 0;
}
