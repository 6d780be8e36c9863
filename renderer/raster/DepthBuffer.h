#pragma once
// Per-sample depth of one tile. Reversed depth: the key is 1/w for a perspective view (or -z_ndc for an
// orthographic one), greater = nearer, cleared to -infinity. 1/w is linear in screen space and float's
// relative precision is the same at every magnitude, so two surfaces at z and z(1 + 1e-3) stay ordered
// from z = near = 1e-3 out to 1e5 (a conventional [0,1] z-buffer with near 0.01 loses everything past a
// few hundred units).
#include <cstddef>
#include <limits>
#include <vector>

namespace lucent::raster {

class DepthBuffer {
public:
  DepthBuffer() = default;
  DepthBuffer(int tileSize, int samples) { resize(tileSize, samples); }
  void resize(int tileSize, int samples) {
    stride_ = samples;
    tile_ = tileSize;
    keys_.assign(std::size_t(tileSize) * tileSize * samples, kClear);
  }
  void clear() { std::fill(keys_.begin(), keys_.end(), kClear); }
  // Sample s of tile-local pixel (x, y).
  float* pixel(int x, int y) { return keys_.data() + (std::size_t(y) * tile_ + x) * stride_; }
  const float* pixel(int x, int y) const { return keys_.data() + (std::size_t(y) * tile_ + x) * stride_; }
  static constexpr float kClear = -std::numeric_limits<float>::infinity();

private:
  std::vector<float> keys_;
  int stride_ = 1, tile_ = 0;
};

}  // namespace lucent::raster
