#pragma once
// One channel of an image as the denoisers keep it (row-major floats, no padding), and the tile loop
// they run on: fixed tiles, each computed by whichever worker takes it next, each worker with its own
// scratch, so the result never depends on the thread count.
#include <algorithm>
#include <atomic>
#include <bit>
#include <cmath>
#include <cstddef>
#include <functional>
#include <memory>
#include <vector>

#include "renderer/core/Parallel.h"

namespace lucent::denoise {

struct Plane {
  int w = 0, h = 0;
  std::vector<float> v;
  // Reuses the allocation when the size does not grow.
  void resize(int width, int height) {
    w = width, h = height;
    v.resize(std::size_t(width) * std::size_t(height));
  }
  void fill(float x) { std::fill(v.begin(), v.end(), x); }
  float* row(int y) { return v.data() + std::size_t(y) * std::size_t(w); }
  const float* row(int y) const { return v.data() + std::size_t(y) * std::size_t(w); }
  float& at(int x, int y) { return v[std::size_t(y) * std::size_t(w) + std::size_t(x)]; }
  float at(int x, int y) const { return v[std::size_t(y) * std::size_t(w) + std::size_t(x)]; }
  std::size_t bytes() const { return v.capacity() * sizeof(float); }
};

// A rectangle [x0, x1) x [y0, y1).
struct Rect {
  int x0 = 0, y0 = 0, x1 = 0, y1 = 0;
  int width() const { return x1 - x0; }
  int height() const { return y1 - y0; }
  bool empty() const { return x1 <= x0 || y1 <= y0; }
};

// Runs fn(tileIndex, rect, worker) for every tile of a width x height grid of `tileSize` tiles whose
// index i satisfies filter(i) (all when null), on up to `threads` workers (0: all cores). `worker` is in
// [0, workers(threads)): the caller's per-worker scratch slot.
inline int workers(int threads) { return std::max(1, resolveThreadCount(threads)); }
inline void forEachTile(int width, int height, int tileSize, int threads,
                        const std::function<void(int, const Rect&, int)>& fn,
                        const std::function<bool(int, int)>& filter = nullptr) {
  const int tx = (width + tileSize - 1) / tileSize, ty = (height + tileSize - 1) / tileSize;
  std::vector<int> tiles;
  tiles.reserve(std::size_t(tx) * std::size_t(ty));
  for (int by = 0; by < ty; ++by)
    for (int bx = 0; bx < tx; ++bx)
      if (!filter || filter(bx, by)) tiles.push_back(by * tx + bx);
  const int n = int(tiles.size());
  const int nw = std::min(workers(threads), std::max(n, 1));
  std::atomic<int> next{0};
  parallelFor(nw, nw, [&](int worker) {
    for (int k = next.fetch_add(1, std::memory_order_relaxed); k < n; k = next.fetch_add(1, std::memory_order_relaxed)) {
      const int i = tiles[std::size_t(k)], bx = i % tx, by = i / tx;
      const Rect r{bx * tileSize, by * tileSize, std::min(width, (bx + 1) * tileSize), std::min(height, (by + 1) * tileSize)};
      fn(i, r, worker);
    }
  });
}

// Box filter of radius r (the mean over the window clipped to the plane), through `tmp`.
void boxFilter(const Plane& in, Plane& out, int r, Plane& tmp);

// exp(x) for x <= 0 to ~1e-6 relative, in a form compilers vectorise (no libm call, no branch): 2^(x
// log2 e) split into the nearest integer power (exponent bits) and Cephes' exp2f polynomial of the rest,
// in [-0.5, 0.5]. Below -87 it is e^-87 (~1.6e-38).
inline float expNeg(float x) {
  x = x > -87.f ? x : -87.f;
  const float t = x * 1.44269504088896341f;
  const float fi = (t + 12582912.f) - 12582912.f;  // round to nearest (1.5 * 2^23)
  const float f = t - fi;
  float p = 1.535336188319500e-4f;
  p = p * f + 1.339887440266574e-3f;
  p = p * f + 9.618437357674640e-3f;
  p = p * f + 5.550332471162809e-2f;
  p = p * f + 2.402264791363012e-1f;
  p = p * f + 6.931472028550421e-1f;
  p = p * f + 1.f;
  return p * std::bit_cast<float>((int(fi) + 127) << 23);
}

}  // namespace lucent::denoise
