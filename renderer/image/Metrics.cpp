#include "renderer/image/Metrics.h"

#include <cmath>
#include <string>

#include "renderer/core/Error.h"

namespace lucent {

namespace {
void checkSame(const Image& a, const Image& b) {
  if (a.width != b.width || a.height != b.height || a.rgb.size() != b.rgb.size())
    throw Error("image metric: sizes differ (" + std::to_string(a.width) + "x" + std::to_string(a.height) +
                " vs " + std::to_string(b.width) + "x" + std::to_string(b.height) + ")");
}
}  // namespace

double relativeRmse(const Image& a, const Image& reference) {
  checkSame(a, reference);
  if (a.rgb.empty()) return 0.0;
  double acc = 0.0;
  for (std::size_t i = 0; i < a.rgb.size(); ++i) {
    const double d = double(a.rgb[i]) - double(reference.rgb[i]);
    const double r = reference.rgb[i];
    acc += d * d / (r * r + 0.01);
  }
  return std::sqrt(acc / double(a.rgb.size()));
}

double rmse(const Image& a, const Image& b) {
  checkSame(a, b);
  if (a.rgb.empty()) return 0.0;
  double acc = 0.0;
  for (std::size_t i = 0; i < a.rgb.size(); ++i) {
    const double d = double(a.rgb[i]) - double(b.rgb[i]);
    acc += d * d;
  }
  return std::sqrt(acc / double(a.rgb.size()));
}

double maxAbsDiff(const Image& a, const Image& b) {
  checkSame(a, b);
  double m = 0.0;
  for (std::size_t i = 0; i < a.rgb.size(); ++i) {
    const double d = std::abs(double(a.rgb[i]) - double(b.rgb[i]));
    // NaN compares false: make a NaN difference the largest possible so it is never missed.
    if (!(d <= m)) m = std::isnan(d) ? std::numeric_limits<double>::infinity() : d;
  }
  return m;
}

DVec3 meanColor(const Image& img) {
  DVec3 s(0.0);
  const std::size_t n = img.rgb.size() / 3;
  if (n == 0) return s;
  for (std::size_t i = 0; i < n; ++i) s += DVec3(img.rgb[3 * i], img.rgb[3 * i + 1], img.rgb[3 * i + 2]);
  return s / double(n);
}

double meanValue(const Image& img) {
  const DVec3 m = meanColor(img);
  return (m.x + m.y + m.z) / 3.0;
}

std::size_t countNonFinite(const Image& img) {
  std::size_t bad = 0;
  for (std::size_t i = 0; i + 2 < img.rgb.size(); i += 3)
    if (!std::isfinite(img.rgb[i]) || !std::isfinite(img.rgb[i + 1]) || !std::isfinite(img.rgb[i + 2])) ++bad;
  return bad;
}

}  // namespace lucent
