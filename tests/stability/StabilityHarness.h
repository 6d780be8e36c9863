#pragma once
// Shared helpers of the stability suite: scenes go through the real parser and the render facade
// (RenderSession + render()), and every result is read with the statistics the film itself keeps.
#include <cmath>
#include <cstdlib>
#include <memory>
#include <string>
#include <vector>

#include "renderer/core/Error.h"
#include "renderer/image/ImageIO.h"
#include "renderer/render/Render.h"
#include "renderer/scene/SceneParser.h"

namespace lucent::stability {

struct Result {
  Film film;
  RenderReport report;
  Image image;
  std::uint64_t counter(Counters::Id id) const { return report.counters[id]; }
};

inline SceneDesc parse(const std::string& json) {
  ParseOptions o;
  o.base_dir = std::filesystem::temp_directory_path();
  return parseScene(json, o);
}

inline Result renderDesc(SceneDesc desc) {
  if (desc.render.threads == 0) desc.render.threads = 2;
  RenderSession session(std::make_shared<const SceneDesc>(std::move(desc)));
  session.film().keepSampleVariance();  // the per-pixel statistics below read the sums of squares
  StopToken stop;
  Result r;
  r.report = render(session, nullptr, stop);
  r.film = session.film();
  r.image = r.film.resolve();
  return r;
}

inline Result renderJson(const std::string& json) { return renderDesc(parse(json)); }

// For looking at a case: with LUCENT_STABILITY_DUMP=<dir> set, writes <dir>/<name>.exr and .png.
inline void dump(const Image& img, const std::string& name) {
  const char* dir = std::getenv("LUCENT_STABILITY_DUMP");
  if (!dir) return;
  writeImageAtomic(std::filesystem::path(dir) / (name + ".exr"), img);
  writeImageAtomic(std::filesystem::path(dir) / (name + ".png"), img);
}

// Variance of one pixel's mean (channel c), from the film's sums: s^2 / n with the unbiased s^2.
inline double varOfMean(const Film::Pixel& p, int c) {
  if (p.n < 2) return 0.0;
  const double n = double(p.n), m = p.sum[c] / n;
  const double s2 = std::max(0.0, (p.sumSq[c] / n - m * m) * n / (n - 1.0));
  return s2 / n;
}
inline double pixelMean(const Film::Pixel& p, int c) { return p.n ? p.sum[c] / double(p.n) : 0.0; }

struct Estimate {
  double mean = 0, sigma = 0;  // the image mean (all pixels, channel c) and its standard error
};
// Pixels use decorrelated sample sequences, so the variance of the image mean is the sum of the
// pixels' variances over N^2.
inline Estimate imageMean(const Film& f, int c = 0) {
  double s = 0, v = 0;
  const double N = double(f.width()) * f.height();
  for (int y = 0; y < f.height(); ++y)
    for (int x = 0; x < f.width(); ++x) {
      s += pixelMean(f.pixel(x, y), c);
      v += varOfMean(f.pixel(x, y), c);
    }
  return {s / N, std::sqrt(v) / N};
}

inline bool allFinite(const Image& img) {
  for (float v : img.rgb)
    if (!std::isfinite(v)) return false;
  return true;
}
inline float maxValue(const Image& img) {
  float m = -kInfinity;
  for (float v : img.rgb) m = std::max(m, v);
  return m;
}

// Per-pixel two-sample z statistics of two films of the same size, channel-wise. `floor` is an
// absolute noise floor (deterministic pixels have zero variance and would otherwise need bit equality).
struct ZReport {
  double maxAbsZ = 0;
  double fracOver = 0;   // fraction of pixel-channels with |z| > threshold
  double meanZ = 0;      // z of the difference of the image means
};
inline ZReport zTest(const Film& a, const Film& b, double threshold, double floor = 1e-4) {
  ZReport r;
  std::size_t over = 0, count = 0;
  double dsum = 0, vsum = 0;
  for (int y = 0; y < a.height(); ++y)
    for (int x = 0; x < a.width(); ++x)
      for (int c = 0; c < 3; ++c) {
        const double d = pixelMean(a.pixel(x, y), c) - pixelMean(b.pixel(x, y), c);
        const double ma = std::fabs(pixelMean(a.pixel(x, y), c)) + std::fabs(pixelMean(b.pixel(x, y), c));
        const double v = varOfMean(a.pixel(x, y), c) + varOfMean(b.pixel(x, y), c);
        const double z = d / std::sqrt(v + sqr(float(floor * (1.0 + ma))));
        r.maxAbsZ = std::max(r.maxAbsZ, std::fabs(z));
        if (std::fabs(z) > threshold) ++over;
        ++count;
        dsum += d;
        vsum += v;
      }
  r.fracOver = double(over) / double(count);
  r.meanZ = dsum / std::sqrt(vsum + sqr(float(floor)) * double(count));
  return r;
}

// JSON number formatting with full float precision.
inline std::string num(double v) {
  char buf[64];
  std::snprintf(buf, sizeof buf, "%.9g", v);
  return buf;
}
inline std::string vec(const Vec3& v) { return "[" + num(v.x) + "," + num(v.y) + "," + num(v.z) + "]"; }
inline std::string vec(double x, double y, double z) { return "[" + num(x) + "," + num(y) + "," + num(z) + "]"; }

// Closed meshes as JSON shape fragments (without the material).
// An axis-aligned box [lo, hi], outward-facing counter-clockwise triangles, 8 shared vertices.
// inward: every face wound counter-clockwise seen from inside (a one-sided emitter facing in).
inline std::string boxMesh(const Vec3& lo, const Vec3& hi, bool inward = false) {
  std::string p = "[";
  for (int i = 0; i < 8; ++i) {
    const Vec3 v((i & 1) ? hi.x : lo.x, (i & 2) ? hi.y : lo.y, (i & 4) ? hi.z : lo.z);
    p += (i ? "," : "") + num(v.x) + "," + num(v.y) + "," + num(v.z);
  }
  p += "]";
  // Faces -x, +x, -y, +y, -z, +z as two triangles each, wound outward.
  const char* idx = inward ? "[0,6,4, 0,2,6, 1,7,3, 1,5,7, 0,5,1, 0,4,5, 2,7,6, 2,3,7, 0,3,2, 0,1,3, 4,7,5, 4,6,7]"
                           : "[0,4,6, 0,6,2, 1,3,7, 1,7,5, 0,1,5, 0,5,4, 2,6,7, 2,7,3, 0,2,3, 0,3,1, 4,5,7, 4,7,6]";
  return std::string("\"type\":\"mesh\",\"positions\":") + p + ",\"indices\":" + idx;
}

}  // namespace lucent::stability
