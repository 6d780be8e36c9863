// Accuracy against time (issue 7): for every example scene, the true relative error (CONTRACT §4 measure)
// against a high-spp reference as a function of wall time, for the sampler, light-sampling strategy,
// Russian roulette depth, max_depth (bias), Whitted and raster; then the rasterizer's own knobs (MSAA,
// supersample passes, texture filters with ns per lookup, shadow-map size and PCF/PCSS against the path
// tracer's shadows). Writes docs/accuracy.md with tables and log-log SVG plots; every number in it is
// measured by this program on the machine it runs on.
//
//   build/bin/bench_accuracy [--out docs/accuracy.md] [--cache DIR] [--quick] [--check]
//                            [--size N] [--budget S] [--ref-spp N] [--ref-seconds S] [--threads N]
//
// --quick: small films and budgets (the ctest smoke test); --check: after writing, verify that every
// table has rows and every plot the document links exists (exit 1 otherwise). References are cached
// under --cache (default <build>/accuracy-cache), keyed by the scene file's content and the settings.
#include <algorithm>
#include <array>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <ctime>
#include <filesystem>
#include <fstream>
#include <iterator>
#include <functional>
#include <map>
#include <memory>
#include <sstream>
#include <stdexcept>
#include <string>
#include <vector>

#include "renderer/core/Timer.h"
#include "renderer/shading/Texture.h"
#include "tests/accuracy/AccuracyHarness.h"
#include "tests/bench/BenchCache.h"
#include "tests/trace/SceneBuilders.h"

using namespace lucent;
using namespace lucent::accuracy;
namespace fs = std::filesystem;

namespace {

struct Options {
  fs::path out = fs::path(LUCENT_SOURCE_DIR) / "docs" / "accuracy.md";
  fs::path cache = fs::path(LUCENT_BINARY_DIR) / "accuracy-cache";
  bool quick = false;
  bool check = false;
  int size = 128;           // larger film side of the example scenes (at least 128: errors of real images)
  double budget = 4.0;      // seconds per measured series
  int refSpp = 4096;        // path references
  double refSeconds = 45;   // cap on one reference's render time
  int threads = 0;
  std::string command;
};

// ---------------------------------------------------------------------------------------------------
// Series: error against time.

struct Point {
  double seconds = 0;
  std::uint64_t spp = 0;
  double error = 0;     // true, against the reference
  double estimate = 0;  // the job's own
};

struct Series {
  std::string name;
  double floor = 0;  // the reference's own noise: errors below it are not resolved
  std::vector<Point> points;
  double setupSeconds = 0;
};

struct Reference {
  Image image;
  double ownError = 0;  // removed in quadrature from measured differences (0: not removed)
  std::uint64_t spp = 0;
  double seconds = 0;
  bool cached = false;
};

std::string fmt(const char* f, double v) {
  char b[64];
  std::snprintf(b, sizeof b, f, v);
  return b;
}

using bench::fnv1a;
using bench::readFile;

// A reference is a pure function of (scene, settings, film size): cache it under that key.
std::string referenceKey(const std::string& tag, const SceneDesc& s, const std::string& sceneSource) {
  std::string k = tag + "|" + sceneSource + "|" + renderSettingsToJson(s.render) + "|" +
                  std::to_string(s.film.width) + "x" + std::to_string(s.film.height);
  char b[32];
  std::snprintf(b, sizeof b, "%016llx", static_cast<unsigned long long>(fnv1a(k)));
  return tag + "-" + b + ".ref";
}

bool loadReference(const fs::path& file, Reference& r) {
  std::ifstream in(file, std::ios::binary);
  if (!in) return false;
  int w = 0, h = 0;
  in.read(reinterpret_cast<char*>(&w), sizeof w);
  in.read(reinterpret_cast<char*>(&h), sizeof h);
  if (!in || w <= 0 || h <= 0 || w > 8192 || h > 8192) return false;
  r.image = Image::make(w, h);
  in.read(reinterpret_cast<char*>(r.image.rgb.data()), std::streamsize(r.image.rgb.size() * sizeof(float)));
  in.read(reinterpret_cast<char*>(&r.ownError), sizeof r.ownError);
  in.read(reinterpret_cast<char*>(&r.spp), sizeof r.spp);
  in.read(reinterpret_cast<char*>(&r.seconds), sizeof r.seconds);
  if (!in) return false;
  r.cached = true;
  return true;
}

void saveReference(const fs::path& file, const Reference& r) {
  fs::create_directories(file.parent_path());
  const fs::path tmp = file.string() + ".tmp";
  {
    std::ofstream out(tmp, std::ios::binary);
    out.write(reinterpret_cast<const char*>(&r.image.width), sizeof r.image.width);
    out.write(reinterpret_cast<const char*>(&r.image.height), sizeof r.image.height);
    out.write(reinterpret_cast<const char*>(r.image.rgb.data()), std::streamsize(r.image.rgb.size() * sizeof(float)));
    out.write(reinterpret_cast<const char*>(&r.ownError), sizeof r.ownError);
    out.write(reinterpret_cast<const char*>(&r.spp), sizeof r.spp);
    out.write(reinterpret_cast<const char*>(&r.seconds), sizeof r.seconds);
  }
  fs::rename(tmp, file);
}

// Renders (or loads) a reference: `s` at spp (or refSeconds, whichever comes first) as two independent
// halves (seeds 987654 and 987655) averaged. The halves measure the reference's own noise without
// trusting the film's estimate (which assumes i.i.d. samples and is dishonest for Sobol, stratified
// raster passes and fireflies): E rel(A, B)^2 = 2 s^2, so the average's noise is rel(A, B) / 2.
Reference reference(const Options& o, const std::string& tag, SceneDesc s, const std::string& source, int spp) {
  s.render.spp = std::max(1, spp / 2);
  s.render.seconds = o.refSeconds / 2;
  s.render.target_error.reset();
  s.render.threads = o.threads;
  s.render.seed = 987654;
  const fs::path file = o.cache / referenceKey(tag + "-v3", s, source);
  Reference r;
  if (!loadReference(file, r)) {
    std::fprintf(stderr, "  reference %s: rendering %dx%d, 2 x %d spp / %.0f s ...\n", tag.c_str(), s.film.width,
                 s.film.height, s.render.spp, o.refSeconds / 2);
    Rendered a, b;
    if (s.render.mode == RenderMode::Raster) {
      // The rasterizer's jitter depends on the sample index only, not on the seed: the halves take
      // disjoint sample ranges far from the measured jobs' [0, n).
      auto range = [&](std::uint64_t first) {
        auto scene = std::make_shared<SceneDesc>(s);
        RenderSession session(scene);
        StopToken stop;
        Counters c;
        Timer t;
        session.renderSamples(first, static_cast<std::uint32_t>(s.render.spp), stop, c);
        Rendered x;
        x.report.seconds = t.seconds();
        x.report.spp = static_cast<std::uint64_t>(s.render.spp);
        x.image = session.film().resolve();
        return x;
      };
      a = range(1u << 20);
      b = range(1u << 21);
    } else {
      a = renderScene(s);
      s.render.seed = 987655;
      b = renderScene(s);
    }
    r.image = a.image;
    for (std::size_t i = 0; i < r.image.rgb.size(); ++i) r.image.rgb[i] = 0.5f * (a.image.rgb[i] + b.image.rgb[i]);
    r.ownError = 0.5 * relativeRmse(a.image, b.image);
    r.spp = a.report.spp + b.report.spp;
    r.seconds = a.report.seconds + b.report.seconds;
    saveReference(file, r);
  }
  return r;
}

// Runs `s` progressively for the time budget, measuring the true error after every pass.
Series measure(const Options& o, const std::string& name, SceneDesc s, const Reference& ref) {
  s.render.spp = std::min(s.render.spp, limits::kMaxSpp);
  s.render.seconds = o.budget;
  s.render.target_error.reset();
  s.render.seed = 1;
  s.render.threads = o.threads;
  Series series;
  series.name = name;
  series.floor = ref.ownError;
  const Rendered r = renderScene(s, [&](const Film& film, const RenderReport& rep) {
    // The callback runs between passes, outside the render timer.
    const PassReport& p = rep.passes.back();
    series.points.push_back({p.seconds, p.spp, trueError(film.resolve(), ref.image, ref.ownError), p.error});
  });
  series.setupSeconds = r.report.setup_seconds;
  std::fprintf(stderr, "    %-28s %6llu spp %6.2f s  error %.4f\n", name.c_str(),
               static_cast<unsigned long long>(r.report.spp), r.report.seconds,
               series.points.empty() ? 0.0 : series.points.back().error);
  return series;
}

// First measured time at which the error is at or below `level` ("—" if never within the budget;
// "(ref)" if the reference's own noise is too large to tell).
std::string timeToReach(const Series& s, double level) {
  if (s.floor >= 0.7 * level) return "(ref)";
  for (const Point& p : s.points)
    if (p.error <= level) return p.seconds < 0.01 ? fmt("%.4f", p.seconds) : fmt("%.2f", p.seconds);
  return "—";
}

// ---------------------------------------------------------------------------------------------------
// Output: markdown tables and SVG log-log plots.

struct Doc {
  std::ostringstream md;
  fs::path plotDir;        // absolute
  std::string plotPrefix;  // relative to the document
  std::vector<std::string> plots;
  int tables = 0;
};

void svgPlot(Doc& doc, const std::string& file, const std::string& title, const std::vector<Series>& series,
             const std::string& xlabel = "render seconds", bool xIsSpp = false) {
  const char* colours[] = {"#1f77b4", "#d62728", "#2ca02c", "#ff7f0e", "#9467bd", "#8c564b", "#e377c2", "#17becf"};
  double x0 = 1e300, x1 = -1e300, y0 = 1e300, y1 = -1e300;
  for (const Series& s : series)
    for (const Point& p : s.points) {
      const double x = xIsSpp ? double(p.spp) : p.seconds;
      if (!(x > 0) || !(p.error > 0)) continue;
      x0 = std::min(x0, x), x1 = std::max(x1, x), y0 = std::min(y0, p.error), y1 = std::max(y1, p.error);
    }
  if (!(x0 < x1)) x0 = 1e-3, x1 = 1;
  if (!(y0 < y1)) y0 = 1e-3, y1 = 1;
  y0 = std::min(y0, 0.008);  // keep the 1 % line in view
  const double lx0 = std::floor(std::log10(x0)), lx1 = std::ceil(std::log10(x1));
  const double ly0 = std::floor(std::log10(y0)), ly1 = std::ceil(std::log10(y1));
  const double W = 640, H = 400, L = 70, R = 190, T = 30, B = 50;
  auto X = [&](double x) { return L + (std::log10(x) - lx0) / std::max(1e-9, lx1 - lx0) * (W - L - R); };
  auto Y = [&](double y) { return H - B - (std::log10(y) - ly0) / std::max(1e-9, ly1 - ly0) * (H - T - B); };
  std::ostringstream s;
  s << "<svg xmlns=\"http://www.w3.org/2000/svg\" width=\"" << W << "\" height=\"" << H
    << "\" font-family=\"sans-serif\" font-size=\"11\">\n<rect width=\"100%\" height=\"100%\" fill=\"white\"/>\n";
  s << "<text x=\"" << W / 2 - 60 << "\" y=\"18\" font-size=\"13\">" << title << "</text>\n";
  for (double e = lx0; e <= lx1; e += 1) {
    s << "<line x1=\"" << X(std::pow(10, e)) << "\" y1=\"" << T << "\" x2=\"" << X(std::pow(10, e)) << "\" y2=\""
      << H - B << "\" stroke=\"#ddd\"/>\n<text x=\"" << X(std::pow(10, e)) - 12 << "\" y=\"" << H - B + 15 << "\">"
      << fmt("%g", std::pow(10, e)) << "</text>\n";
  }
  for (double e = ly0; e <= ly1; e += 1) {
    s << "<line x1=\"" << L << "\" y1=\"" << Y(std::pow(10, e)) << "\" x2=\"" << W - R << "\" y2=\""
      << Y(std::pow(10, e)) << "\" stroke=\"#ddd\"/>\n<text x=\"" << 8 << "\" y=\"" << Y(std::pow(10, e)) + 4
      << "\">" << fmt("%g", std::pow(10, e)) << "</text>\n";
  }
  for (double lvl : {0.1, 0.03, 0.01})
    if (lvl >= std::pow(10, ly0) && lvl <= std::pow(10, ly1))
      s << "<line x1=\"" << L << "\" y1=\"" << Y(lvl) << "\" x2=\"" << W - R << "\" y2=\"" << Y(lvl)
        << "\" stroke=\"#999\" stroke-dasharray=\"4 3\"/><text x=\"" << W - R - 30 << "\" y=\"" << Y(lvl) - 3
        << "\" fill=\"#666\">" << lvl * 100 << " %</text>\n";
  s << "<rect x=\"" << L << "\" y=\"" << T << "\" width=\"" << W - L - R << "\" height=\"" << H - T - B
    << "\" fill=\"none\" stroke=\"black\"/>\n";
  s << "<text x=\"" << (L + W - R) / 2 - 40 << "\" y=\"" << H - 12 << "\">" << xlabel << " (log)</text>\n";
  s << "<text x=\"14\" y=\"" << (T + H - B) / 2 + 60 << "\" transform=\"rotate(-90 14 " << (T + H - B) / 2 + 60
    << ")\">relative RMSE vs reference (log)</text>\n";
  for (std::size_t i = 0; i < series.size(); ++i) {
    const char* c = colours[i % 8];
    s << "<polyline fill=\"none\" stroke=\"" << c << "\" stroke-width=\"1.8\" points=\"";
    for (const Point& p : series[i].points) {
      const double x = xIsSpp ? double(p.spp) : p.seconds;
      if (x > 0 && p.error > 0) s << X(x) << "," << Y(p.error) << " ";
    }
    s << "\"/>\n";
    s << "<line x1=\"" << W - R + 10 << "\" y1=\"" << T + 10 + 16 * i << "\" x2=\"" << W - R + 30 << "\" y2=\""
      << T + 10 + 16 * i << "\" stroke=\"" << c << "\" stroke-width=\"2\"/><text x=\"" << W - R + 34 << "\" y=\""
      << T + 14 + 16 * i << "\">" << series[i].name << "</text>\n";
  }
  s << "</svg>\n";
  fs::create_directories(doc.plotDir);
  std::ofstream(doc.plotDir / file) << s.str();
  doc.plots.push_back(file);
  doc.md << "\n![" << title << "](" << doc.plotPrefix << file << ")\n\n";
}

void seriesTable(Doc& doc, const std::vector<Series>& series, bool withSetup = false) {
  doc.md << "| variant | spp | render s |" << (withSetup ? " setup s |" : "")
         << " final error | own estimate | t(10 %) s | t(3 %) s | t(1 %) s |\n";
  doc.md << "|---|---:|---:|" << (withSetup ? "---:|" : "") << "---:|---:|---:|---:|---:|\n";
  for (const Series& s : series) {
    const Point last = s.points.empty() ? Point{} : s.points.back();
    doc.md << "| " << s.name << " | " << last.spp << " | " << fmt("%.2f", last.seconds) << " |";
    if (withSetup) doc.md << " " << fmt("%.3f", s.setupSeconds) << " |";
    doc.md << " " << (last.error > 0 ? fmt("%.4f", last.error) : "< " + fmt("%.4f", s.floor)) << " | " << fmt("%.4f", last.estimate) << " | "
           << timeToReach(s, 0.10) << " | " << timeToReach(s, 0.03) << " | " << timeToReach(s, 0.01) << " |\n";
  }
  doc.md << "\n";
  ++doc.tables;
}

// ---------------------------------------------------------------------------------------------------
// Sections.

constexpr int kInfiniteDepth = limits::kMaxDepth;  // "max_depth ∞": Russian roulette ends the paths

void pathScene(const Options& o, Doc& doc, const std::string& name) {
  std::fprintf(stderr, "scene %s\n", name.c_str());
  const std::string source = readFile(scenesDir() / (name + ".json"));
  SceneDesc base = exampleScene(name, o.size);
  const int fileDepth = base.render.max_depth;  // the scene's own max_depth (Whitted uses it)
  base.render.mode = RenderMode::Path;
  base.render.sampler = SamplerType::Sobol;
  base.render.light_sampling = LightStrategy::Mis;
  base.render.rr_depth = 3;
  base.render.max_depth = kInfiniteDepth;
  base.render.spp = limits::kMaxSpp;
  const Reference ref = reference(o, "path-" + name, base, source, o.refSpp);

  doc.md << "## " << name << ".json\n\n"
         << "Film " << base.film.width << "x" << base.film.height << "; reference: path tracer, Sobol, MIS, "
         << "max_depth ∞ (" << kInfiniteDepth << ", Russian roulette from depth 3), " << ref.spp << " spp in "
         << fmt("%.1f", ref.seconds) << " s as two independent halves; its noise, measured from the halves, is "
         << fmt("%.4f", ref.ownError) << " and is removed in quadrature from every measured error"
         << (ref.cached ? " (cached)" : "") << ". "
         << "Unless a row says otherwise the settings are the reference's (another seed); each series runs for "
         << o.budget << " s; the baseline (Sobol, MIS, rr_depth 3, max_depth ∞) is measured once and appears "
         << "in every table.\n\n";

  auto variant = [&](auto&& edit) {
    SceneDesc s = base;
    edit(s);
    return s;
  };
  // The baseline (Sobol, MIS, rr_depth 3, max_depth ∞) appears in every group: measured once, relabelled.
  const Series baseline = measure(o, "baseline", base, ref);
  auto same = [&](const std::string& label) {
    Series s = baseline;
    s.name = label;
    return s;
  };
  {
    doc.md << "### Sampler\n\n";
    std::vector<Series> v{
        measure(o, "independent", variant([](SceneDesc& s) { s.render.sampler = SamplerType::Independent; }), ref),
        same("sobol (Owen-scrambled)")};
    seriesTable(doc, v);
    svgPlot(doc, name + "-sampler.svg", name + ": sampler", v);
  }
  {
    doc.md << "### Light sampling strategy\n\n";
    std::vector<Series> v{
        measure(o, "bsdf only", variant([](SceneDesc& s) { s.render.light_sampling = LightStrategy::Bsdf; }), ref),
        measure(o, "light only", variant([](SceneDesc& s) { s.render.light_sampling = LightStrategy::Light; }), ref),
        same("mis")};
    seriesTable(doc, v);
    svgPlot(doc, name + "-lights.svg", name + ": light sampling", v);
  }
  {
    doc.md << "### Russian roulette start depth\n\n";
    std::vector<Series> v;
    for (int d : {1, 3, 8})
      v.push_back(d == base.render.rr_depth
                      ? same("rr_depth " + std::to_string(d))
                      : measure(o, "rr_depth " + std::to_string(d), variant([d](SceneDesc& s) { s.render.rr_depth = d; }), ref));
    // Off: roulette never starts; paths end at max_depth, so "off" needs a finite depth (64).
    v.push_back(measure(o, "off (max_depth 64)", variant([](SceneDesc& s) {
                          s.render.rr_depth = kInfiniteDepth;
                          s.render.max_depth = 64;
                        }), ref));
    seriesTable(doc, v);
    svgPlot(doc, name + "-rr.svg", name + ": Russian roulette", v);
  }
  {
    doc.md << "### max_depth: bias against time\n\nError against the ∞ reference: a truncated path "
              "converges to a darker image, so its error flattens at its bias.\n\n";
    std::vector<Series> v;
    for (int d : {1, 2, 4, 8})
      v.push_back(measure(o, "max_depth " + std::to_string(d), variant([d](SceneDesc& s) { s.render.max_depth = d; }), ref));
    v.push_back(same("max_depth ∞"));
    seriesTable(doc, v);
    svgPlot(doc, name + "-depth.svg", name + ": max_depth", v);
  }
  {
    doc.md << "### Whitted and raster against the path tracer (same scene, same budget)\n\n"
              "Errors against the path reference: what the approximation misses, and the time it takes. "
              "Setup (BVH build or raster buffers and shadow maps) is listed apart from render time.\n\n";
    std::vector<Series> v{same("path (sobol, mis)"),
                          // Whitted splits at every dielectric hit (2^depth rays): the file's max_depth.
                          measure(o, "whitted (max_depth " + std::to_string(fileDepth) + ")", variant([&](SceneDesc& s) {
                                    s.render.mode = RenderMode::Whitted;
                                    s.render.max_depth = fileDepth;
                                  }), ref),
                          measure(o, "raster (msaa 4)", variant([](SceneDesc& s) {
                                    s.render.mode = RenderMode::Raster;
                                    s.render.msaa = 4;
                                  }), ref)};
    seriesTable(doc, v, true);
    svgPlot(doc, name + "-modes.svg", name + ": path / whitted / raster", v);
  }
}

void rasterSection(const Options& o, Doc& doc) {
  std::fprintf(stderr, "raster\n");
  const std::string name = "raster_demo";
  const std::string source = readFile(scenesDir() / (name + ".json"));
  SceneDesc base = exampleScene(name, o.size);
  base.render.mode = RenderMode::Raster;
  base.render.spp = limits::kMaxSpp;
  // 64x supersampled reference (at least): 16 MSAA samples x passes of jittered supersampling.
  const int refPasses = o.quick ? 8 : 128;  // two halves of 16 x 64 samples per pixel
  SceneDesc refScene = base;
  refScene.render.msaa = 16;
  const Reference ref = reference(o, "raster-" + name, refScene, source, refPasses);
  doc.md << "## Rasterizer (" << name << ".json)\n\n### MSAA and supersampled passes: edge error\n\n"
         << "Film " << base.film.width << "x" << base.film.height << ". Reference: the rasterizer itself, MSAA 16 x "
         << ref.spp << " jittered passes = " << 16 * ref.spp << " samples per pixel, from sample indices the "
         << "measured jobs never reach (noise " << fmt("%.4f", ref.ownError) << "). Shading is "
         << "evaluated per pixel sample, so the difference is almost entirely at geometric and shadow edges. "
         << "Each series accumulates supersample passes (the job's spp) for " << o.budget << " s.\n\n";
  std::vector<Series> v;
  for (int m : {1, 4, 16}) {
    SceneDesc s = base;
    s.render.msaa = m;
    v.push_back(measure(o, "msaa " + std::to_string(m), s, ref));
  }
  seriesTable(doc, v, true);
  svgPlot(doc, "raster-msaa.svg", "raster: MSAA x passes", v);

  // Raster against path on the same scene.
  SceneDesc pathBase = base;
  pathBase.render.mode = RenderMode::Path;
  pathBase.render.max_depth = kInfiniteDepth;
  pathBase.render.sampler = SamplerType::Sobol;
  const Reference pref = reference(o, "path-" + name, pathBase, source, o.refSpp);
  doc.md << "### Raster against the path tracer (same scene, same budget)\n\nPath reference: " << pref.spp
         << " spp, max_depth ∞ (noise " << fmt("%.4f", pref.ownError) << ", removed in quadrature). The "
         << "rasterizer converges to its own approximation (no indirect light, shadow maps), so its error "
         << "flattens at that bias; the path tracer's keeps falling.\n\n";
  SceneDesc r4 = base;
  r4.render.msaa = 4;
  std::vector<Series> w{measure(o, "raster (msaa 4)", r4, pref), measure(o, "path (sobol, mis)", pathBase, pref)};
  seriesTable(doc, w, true);
  svgPlot(doc, "raster-vs-path.svg", "raster_demo: raster vs path", w);
}

// Texture filters on a plane seen at a grazing angle (magnified near the bottom, strongly minified at the
// horizon), through the Texture API directly: error of one filtered lookup per pixel against the box
// integral of the texture over the pixel's footprint, and nanoseconds per lookup.
void textureSection(const Options& o, Doc& doc) {
  std::fprintf(stderr, "textures\n");
  const int W = o.quick ? 48 : 192, H = W / 2;
  const int S = o.quick ? 6 : 16;  // reference supersampling per axis
  // Screen (x, y) in pixels -> uv on a ground plane: depth 1/yn grows towards the horizon at the top.
  auto uvAt = [&](double x, double y) {
    const double yn = (H - y) / H * 0.95 + 0.05;  // 1 at the bottom, 0.05 just under the horizon
    const double z = 1.0 / yn;
    return Vec2(float((x / W - 0.5) * 4.0 * z), float(z * 2.0));
  };
  struct Tex {
    std::string name;
    ColorDesc desc;
  };
  std::vector<Tex> texs;
  {
    ColorDesc c;
    c.kind = ColorDesc::Kind::Checker;
    c.checker_scale = 8;
    c.checker_a = Color(0.85f);
    c.checker_b = Color(0.08f);
    texs.push_back({"checker (procedural, scale 8)", c});
    ColorDesc w;
    w.kind = ColorDesc::Kind::Image;
    w.file = scenesDir() / "textures" / "wood.png";
    texs.push_back({"wood.png (image)", w});
  }
  doc.md << "## Texture filtering\n\nA " << W << "x" << H << " view of a textured ground plane at a grazing "
         << "angle (about 1 texel per pixel at the bottom, many at the horizon). Each filter does one lookup per "
         << "pixel centre with the pixel's uv derivatives; the reference is the pixel's box integral of the "
         << "texture, from " << S << "x" << S << " point lookups (bilinear reconstruction at level 0 for the "
         << "image, exact point values for the checker). ns per lookup: the same lookups timed in a loop on one "
         << "thread.\n\n| texture | filter | relative RMSE | ns / lookup |\n|---|---|---:|---:|\n";
  const std::pair<const char*, TextureFilter> filters[] = {{"nearest", TextureFilter::Nearest},
                                                           {"bilinear", TextureFilter::Bilinear},
                                                           {"bicubic", TextureFilter::Bicubic},
                                                           {"trilinear", TextureFilter::Trilinear}};
  for (const Tex& t : texs) {
    const std::unique_ptr<Texture> tex = makeTexture(t.desc);
    Image ref = Image::make(W, H);
    std::vector<Vec2> uvs;
    std::vector<UvDerivatives> ds;
    for (int y = 0; y < H; ++y)
      for (int x = 0; x < W; ++x) {
        DVec3 acc(0.0);
        for (int j = 0; j < S; ++j)
          for (int i = 0; i < S; ++i)
            acc += DVec3(tex->evaluate(uvAt(x + (i + 0.5) / S, y + (j + 0.5) / S), UvDerivatives{},
                                       TextureFilter::Bilinear));
        ref.set(x, y, Color(acc / double(S * S)));
        const Vec2 c = uvAt(x + 0.5, y + 0.5);
        uvs.push_back(c);
        ds.push_back({uvAt(x + 1.5, y + 0.5) - c, uvAt(x + 0.5, y + 1.5) - c});
      }
    for (const auto& [fname, filter] : filters) {
      Image img = Image::make(W, H);
      for (int y = 0; y < H; ++y)
        for (int x = 0; x < W; ++x) img.set(x, y, tex->evaluate(uvs[y * W + x], ds[y * W + x], filter));
      const double err = relativeRmse(img, ref);
      // Timing: repeat the whole set until it has run for a while.
      double sink = 0;
      std::size_t lookups = 0;
      Timer timer;
      do {
        for (std::size_t k = 0; k < uvs.size(); ++k) sink += tex->evaluate(uvs[k], ds[k], filter).x;
        lookups += uvs.size();
      } while (timer.seconds() < (o.quick ? 0.02 : 0.3));
      const double ns = timer.seconds() * 1e9 / double(lookups);
      if (sink == -1.0) std::fprintf(stderr, "(unreachable)\n");  // keeps the loop from being elided
      doc.md << "| " << t.name << " | " << fname << " | " << fmt("%.4f", err) << " | " << fmt("%.1f", ns) << " |\n";
      std::fprintf(stderr, "    %-30s %-9s error %.4f  %.1f ns\n", t.name.c_str(), fname, err, ns);
    }
  }
  doc.md << "\n";
  ++doc.tables;
}

// Shadow maps against the path tracer's shadows (direct lighting only): a sphere and a box on a diffuse
// floor, under a point light (hard shadows: PCF) and under a spherical area light (soft: PCSS).
void shadowSection(const Options& o, Doc& doc) {
  std::fprintf(stderr, "shadows\n");
  const int size = o.quick ? 32 : 128;
  auto sceneWith = [&](bool areaLight) {
    SceneDesc s;
    s.film = {size, size};
    s.camera.position = {0, 4, 5};
    s.camera.look_at = {0, 0.3f, 0};
    s.camera.fov_y = 45;
    s.render.max_depth = 1;
    const int floor = test::addMaterial(s, test::diffuse({0.7f, 0.7f, 0.7f}));
    const int obj = test::addMaterial(s, test::diffuse({0.6f, 0.3f, 0.2f}));
    test::addQuad(s, {-5, 0, 5}, {10, 0, 0}, {0, 0, -10}, floor);
    test::addSphere(s, {-0.8f, 0.7f, 0}, 0.7f, obj);
    test::addBox(s, 0.9f, -0.2f, {0.8f, 1.0f, 0.8f}, 25.f, obj);
    const Vec3 lightPos{1.5f, 4.f, 1.f};
    const float intensity = 30.f, radius = 0.4f;
    if (areaLight) {
      // Same intensity seen from afar: I = Le * pi * r^2.
      const int lamp = test::addMaterial(s, test::diffuse(Color(0.f), Color(intensity / (kPi * radius * radius))));
      test::addSphere(s, lightPos, radius, lamp);
    } else {
      LightDesc l;
      l.type = LightType::Point;
      l.position = lightPos;
      l.intensity = Color(intensity);
      s.lights.push_back(l);
    }
    return s;
  };
  doc.md << "## Shadow maps against the path tracer\n\nA sphere and a box on a diffuse floor (" << size << "x"
         << size << "), direct lighting only (path tracer max_depth 1 as the reference). Raster: MSAA 4, 4 passes; "
         << "its time is setup (including the shadow-map render) plus render.\n\n";
  doc.md << "| light | shadow filter | shadow map | error vs path | raster setup + render s |\n|---|---|---:|---:|---:|\n";
  for (bool area : {false, true}) {
    SceneDesc path = sceneWith(area);
    path.render.mode = RenderMode::Path;
    path.render.spp = area ? (o.quick ? 64 : 512) : (o.quick ? 16 : 256);
    const Reference ref = reference(o, area ? "shadow-area" : "shadow-point", path, "built-in shadow scene v1",
                                    path.render.spp);
    std::vector<int> sizes = o.quick ? std::vector<int>{128, 1024} : std::vector<int>{256, 512, 1024, 2048, 4096};
    for (int sm : sizes) {
      SceneDesc r = sceneWith(area);
      r.render.mode = RenderMode::Raster;
      r.render.msaa = 4;
      r.render.spp = 4;
      r.render.shadow_map_size = sm;
      r.render.plan = PlanMode::Full;  // soft shadows (PCSS) on for the area light
      r.render.threads = o.threads;
      const Rendered x = renderScene(r);
      const double err = trueError(x.image, ref.image, ref.ownError);
      doc.md << "| " << (area ? "sphere area light r = 0.4" : "point light") << " | "
             << (area ? "PCSS (blocker search + PCF)" : "PCF") << " | " << sm << "² | " << fmt("%.4f", err) << " | "
             << fmt("%.3f", x.report.setup_seconds + x.report.seconds) << " |\n";
      std::fprintf(stderr, "    %s map %d error %.4f\n", area ? "pcss" : "pcf", sm, err);
    }
    doc.md << "| " << (area ? "sphere area light" : "point light") << " | (path tracer reference) | — | "
           << fmt("%.4f", ref.ownError) << " (its noise, " << ref.spp << " spp) | " << fmt("%.3f", ref.seconds)
           << " |\n";
  }
  doc.md << "\n";
  ++doc.tables;
}

std::string shell(const char* cmd) {
  std::string out;
  if (FILE* p = popen(cmd, "r")) {
    char buf[256];
    while (std::fgets(buf, sizeof buf, p)) out += buf;
    pclose(p);
  }
  while (!out.empty() && (out.back() == '\n' || out.back() == ' ')) out.pop_back();
  return out;
}

// --check: every plot linked exists and is an SVG, and the document has the expected tables.
bool checkOutput(const Doc& doc, const fs::path& md) {
  const std::string text = readFile(md);
  bool ok = true;
  for (const std::string& p : doc.plots) {
    const fs::path f = doc.plotDir / p;
    if (!fs::exists(f) || fs::file_size(f) < 200 || readFile(f).find("<polyline") == std::string::npos) {
      std::fprintf(stderr, "check: plot %s missing or empty\n", f.c_str());
      ok = false;
    }
    if (text.find(p) == std::string::npos) {
      std::fprintf(stderr, "check: plot %s not linked\n", p.c_str());
      ok = false;
    }
  }
  std::size_t rows = 0;
  for (std::size_t i = text.find("\n| "); i != std::string::npos; i = text.find("\n| ", i + 1)) ++rows;
  const bool expectRows = rows >= std::size_t(doc.tables) * 3;
  if (doc.tables < 20 || !expectRows || doc.plots.size() < 20) {
    std::fprintf(stderr, "check: %d tables, %zu rows, %zu plots\n", doc.tables, rows, doc.plots.size());
    ok = false;
  }
  if (text.find("t(1 %)") == std::string::npos) ok = false;
  std::fprintf(stderr, "check: %s (%d tables, %zu table rows, %zu plots)\n", ok ? "ok" : "FAILED", doc.tables, rows,
               doc.plots.size());
  return ok;
}

}  // namespace

// The command line as the document shows it: the program by its name, and every path argument relative
// to the repository (the same on every machine and checkout; an absolute path outside it stays as is).
std::string portableCommand(int argc, char** argv) {
  std::string cmd = "bench_accuracy";
  const fs::path root = fs::weakly_canonical(fs::path(LUCENT_SOURCE_DIR));
  for (int i = 1; i < argc; ++i) {
    std::string a = argv[i];
    const bool pathArg = i > 1 && (std::string(argv[i - 1]) == "--out" || std::string(argv[i - 1]) == "--cache");
    if (pathArg) {
      const fs::path rel = fs::weakly_canonical(fs::absolute(a)).lexically_relative(root);
      if (!rel.empty() && *rel.begin() != "..") a = rel.string();
    }
    cmd += " " + a;
  }
  return cmd;
}

int main(int argc, char** argv) {
  Options o;
  o.command = portableCommand(argc, argv);
  auto need = [&](int& i) -> const char* {
    if (i + 1 >= argc) throw std::runtime_error(std::string(argv[i]) + " needs a value");
    return argv[++i];
  };
  bool sizeSet = false, budgetSet = false, refSet = false;
  try {
    for (int i = 1; i < argc; ++i) {
      const std::string a = argv[i];
      if (a == "--out") o.out = need(i);
      else if (a == "--cache") o.cache = need(i);
      else if (a == "--quick") o.quick = true;
      else if (a == "--check") o.check = true;
      else if (a == "--size") o.size = std::stoi(need(i)), sizeSet = true;
      else if (a == "--budget") o.budget = std::stod(need(i)), budgetSet = true;
      else if (a == "--ref-spp") o.refSpp = std::stoi(need(i)), refSet = true;
      else if (a == "--ref-seconds") o.refSeconds = std::stod(need(i));
      else if (a == "--threads") o.threads = std::stoi(need(i));
      else throw std::runtime_error("unknown argument " + a);
    }
    if (o.quick) {
      if (!sizeSet) o.size = 24;
      if (!budgetSet) o.budget = 0.12;
      if (!refSet) o.refSpp = 64;
      o.refSeconds = std::min(o.refSeconds, 3.0);
    }
    if (o.size < 8 || o.size > 2048 || !(o.budget > 0) || o.refSpp < 1) throw std::runtime_error("bad sizes");
  } catch (const std::exception& e) {
    std::fprintf(stderr, "error: %s\nusage: bench_accuracy [--out FILE.md] [--cache DIR] [--quick] [--check] "
                         "[--size N] [--budget S] [--ref-spp N] [--ref-seconds S] [--threads N]\n", e.what());
    return 2;
  }

  try {
    Doc doc;
    o.out = fs::absolute(o.out);
    doc.plotDir = o.out.parent_path() / "accuracy";
    doc.plotPrefix = "accuracy/";
    const std::string loadBefore = shell("cut -d' ' -f1-3 /proc/loadavg");
    const auto wallStart = std::chrono::steady_clock::now();
    std::ostringstream body;

    for (const char* scene : {"cornell", "materials", "textured", "obj_demo"}) pathScene(o, doc, scene);
    rasterSection(o, doc);
    textureSection(o, doc);
    shadowSection(o, doc);

    const double wall = std::chrono::duration<double>(std::chrono::steady_clock::now() - wallStart).count();
    const std::string loadAfter = shell("cut -d' ' -f1-3 /proc/loadavg");
    std::time_t now = std::time(nullptr);
    char date[64];
    std::strftime(date, sizeof date, "%Y-%m-%d %H:%M UTC", std::gmtime(&now));
    std::ostringstream head;
    head << "# What accuracy costs in time\n\n"
         << "<!-- Generated by tests/bench/accuracy (bench_accuracy); do not edit by hand (the ETA section is tests/bench/eta's). -->\n\n"
         << "Generated by `" << o.command << "` on " << date << " (" << fmt("%.0f", wall) << " s wall).  \n"
         << "Machine: " << shell("nproc") << " cores, " << shell("lscpu | sed -n 's/^Model name: *//p' | head -1")
         << "; load average " << loadBefore << " at the start, " << loadAfter << " at the end.  \n"
         << "Regenerate with `tests/bench/accuracy/run.sh` (builds `bench_accuracy` and runs it; "
            "`--quick` is the CI smoke size).\n\n"
         << "**Read the times with care:** the machine is shared with other builds and jobs (see the load "
            "average), so wall times are noisy, often by 2x; the errors are exact for the seeds used.\n\n"
         << "Error is the relative RMSE of CONTRACT §4, `sqrt(mean over pixels and channels of (a - ref)² / "
            "(ref² + 0.01))`, against a reference rendered here with other seeds, as two independent halves whose "
            "difference measures the reference's own noise; that noise is removed in quadrature (E|a - ref|² = "
            "var a + var ref), errors below it print as \"< noise\", and a level within reach of it prints "
            "\"(ref)\" instead of a time. Each table gives the time (render seconds, cumulative "
            "over passes; setup apart) at which a series first reached 10 %, 3 % and 1 % error, \"—\" when it "
            "did not within its budget; \"own estimate\" is the job's own error estimate at the end, for "
            "comparison with the true error (the octave-split estimate of docs/rendering.md, \"The error "
            "estimate\"). Plots are log-log, error against render time.\n\n";
    if (o.quick) head << "*Quick (smoke-test) size: numbers are not meaningful.*\n\n";
    fs::create_directories(o.out.parent_path());
    {
      // tests/bench/eta writes its section between these markers: keep it.
      std::string kept;
      if (std::ifstream in(o.out); in) {
        const std::string old((std::istreambuf_iterator<char>(in)), std::istreambuf_iterator<char>());
        const auto a = old.find("<!-- eta:begin -->"), b = old.find("<!-- eta:end -->");
        if (a != std::string::npos && b != std::string::npos && b > a)
          kept = "\n" + old.substr(a, b + std::strlen("<!-- eta:end -->") - a) + "\n";
      }
      std::ofstream out(o.out);
      out << head.str() << doc.md.str() << kept;
      if (!out) throw std::runtime_error("cannot write " + o.out.string());
    }
    std::fprintf(stderr, "wrote %s and %zu plots in %s (%.0f s)\n", o.out.c_str(), doc.plots.size(),
                 doc.plotDir.c_str(), wall);
    if (o.check && !checkOutput(doc, o.out)) return 1;
  } catch (const std::exception& e) {
    std::fprintf(stderr, "error: %s\n", e.what());
    return 1;
  }
  return 0;
}
