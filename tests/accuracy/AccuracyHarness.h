#pragma once
// Shared by test_accuracy and bench_accuracy: load an example scene at a reduced resolution, render it
// progressively with a per-pass observer, and measure the true relative error against a reference.
#include <algorithm>
#include <cmath>
#include <filesystem>
#include <functional>
#include <memory>
#include <string>
#include <vector>

#include "renderer/image/Metrics.h"
#include "renderer/render/Render.h"
#include "renderer/scene/SceneParser.h"

namespace lucent::accuracy {

inline std::filesystem::path scenesDir() { return std::filesystem::path(LUCENT_SOURCE_DIR) / "scenes"; }

// The example scene `name` (file stem in scenes/) with its film scaled so that the larger side is `size`
// pixels (the camera keeps its aspect ratio because it follows the film).
inline SceneDesc exampleScene(const std::string& name, int size) {
  SceneDesc s = loadSceneFile(scenesDir() / (name + ".json"));
  const double scale = double(size) / double(std::max(s.film.width, s.film.height));
  s.film.width = std::max(1, int(std::lround(s.film.width * scale)));
  s.film.height = std::max(1, int(std::lround(s.film.height * scale)));
  s.render.seconds.reset();
  s.render.target_error.reset();
  return s;
}

struct Rendered {
  RenderReport report;
  Image image;
  double ownError = 0;  // the film's estimate at the end
  double iidError = 0;  // the estimate as if the samples were independent (s^2 / n), for comparison
  double rate = 1;      // the film's measured exponent of var(mean) ~ spp^-rate
};

// Renders `scene` to completion; `onPass` (optional) sees every pass.
inline Rendered renderScene(const SceneDesc& scene, const PassCallback& onPass = {}) {
  auto s = std::make_shared<SceneDesc>(scene);
  RenderSession session(s);
  session.film().keepSampleVariance();  // for the i.i.d. estimate, compared against
  StopToken stop;
  Rendered r;
  r.report = render(session, onPass, stop);
  r.image = session.film().resolve();
  r.ownError = session.film().errorEstimate();
  r.iidError = session.film().iidErrorEstimate();
  r.rate = session.film().errorRate();
  return r;
}

// The true relative RMSE (CONTRACT §4 measure) of `image` against a noisy reference whose own
// estimated relative error is `referenceError`. E[(a - b)^2] = var(a) + var(b) for independent renders,
// so the reference's share is removed in quadrature; clamped at 0 when the difference is all reference
// noise.
inline double trueError(const Image& image, const Image& reference, double referenceError) {
  const double e = relativeRmse(image, reference);
  return std::sqrt(std::max(0.0, e * e - referenceError * referenceError));
}

// Least-squares slope of log(y) against log(x).
inline double logLogSlope(const std::vector<double>& x, const std::vector<double>& y) {
  double sx = 0, sy = 0, sxx = 0, sxy = 0;
  int n = 0;
  for (std::size_t i = 0; i < x.size() && i < y.size(); ++i) {
    if (!(x[i] > 0) || !(y[i] > 0)) continue;
    const double lx = std::log(x[i]), ly = std::log(y[i]);
    sx += lx, sy += ly, sxx += lx * lx, sxy += lx * ly;
    ++n;
  }
  const double d = n * sxx - sx * sx;
  if (n < 2 || !(std::fabs(d) > 0)) return std::nan("");
  return (n * sxy - sx * sy) / d;
}

}  // namespace lucent::accuracy
