#include "renderer/denoise/Plane.h"

namespace lucent::denoise {

void boxFilter(const Plane& in, Plane& out, int r, Plane& tmp) {
  const int w = in.w, h = in.h;
  tmp.resize(w, h);
  out.resize(w, h);
  // Rows: running sums over the clipped window, divided by its width.
  for (int y = 0; y < h; ++y) {
    const float* s = in.row(y);
    float* d = tmp.row(y);
    double acc = 0.0;
    for (int x = 0; x < std::min(r, w); ++x) acc += s[x];
    for (int x = 0; x < w; ++x) {
      if (x + r < w) acc += s[x + r];
      if (x - r - 1 >= 0) acc -= s[x - r - 1];
      const int n = std::min(w - 1, x + r) - std::max(0, x - r) + 1;
      d[x] = float(acc / n);
    }
  }
  // Columns, the same; a row of doubles keeps the running sums exact enough at any height.
  std::vector<double> acc(std::size_t(w), 0.0);
  for (int y = 0; y < std::min(r, h); ++y) {
    const float* s = tmp.row(y);
    for (int x = 0; x < w; ++x) acc[x] += s[x];
  }
  for (int y = 0; y < h; ++y) {
    if (y + r < h) {
      const float* s = tmp.row(y + r);
      for (int x = 0; x < w; ++x) acc[x] += s[x];
    }
    if (y - r - 1 >= 0) {
      const float* s = tmp.row(y - r - 1);
      for (int x = 0; x < w; ++x) acc[x] -= s[x];
    }
    const int n = std::min(h - 1, y + r) - std::max(0, y - r) + 1;
    float* d = out.row(y);
    for (int x = 0; x < w; ++x) d[x] = float(acc[x] / n);
  }
}

}  // namespace lucent::denoise
