#pragma once
// Per-sample depth of one tile. Reversed depth: the key is 1/w for a perspective view (or -z_ndc for an
// orthographic one), greater = nearer, cleared to -infinity. 1/w is linear in screen space and float's
// relative precision is the same at every magnitude, so two surfaces at z and z(1 + 1e-3) stay ordered
// from z = near = 1e-3 out to 1e5 (a conventional [0,1] z-buffer with near 0.01 loses everything past a
// few hundred units).
//
// Layout: quad-major, so that the tile loop tests a whole 2x2 quad with one vector per sample index:
// quad (qx, qy) = pixels (2qx.., 2qy..) holds 4*S floats, sample s of pixel p = 2*dy + dx at 4*s + p.
//
// Hierarchical Z: per quad the smallest of its keys (its farthest sample), kept by the tile loop when it
// writes the quad, and per 8x8-pixel block a lower bound of its keys. Keys only grow under the depth
// test, so a bound stays valid as samples are written; a block written since its bound was taken is
// marked dirty, and the bound is refreshed from its 16 quads only when a triangle's rejection needs it.
#include <algorithm>
#include <cstddef>
#include <cstdint>
#include <cstring>
#include <limits>
#include <vector>

namespace lucent::raster {

class DepthBuffer {
public:
  static constexpr int kBlock = 8;  // pixels per hierarchical-Z block side
  DepthBuffer() = default;
  DepthBuffer(int tileSize, int samples) { resize(tileSize, samples); }
  void resize(int tileSize, int samples) {
    samples_ = samples;
    quadsX_ = (tileSize + 1) / 2;
    blocksX_ = (tileSize + kBlock - 1) / kBlock;
    keys_.assign(std::size_t(quadsX_) * quadsX_ * 4 * samples, kClear);
    quadMin_.assign(std::size_t(quadsX_) * quadsX_, kClear);
    zmin_.assign(std::size_t(blocksX_) * blocksX_, kClear);
    dirty_.assign(zmin_.size(), 0);
  }
  void clear() {
    std::fill(keys_.begin(), keys_.end(), kClear);
    std::fill(quadMin_.begin(), quadMin_.end(), kClear);
    std::fill(zmin_.begin(), zmin_.end(), kClear);
    std::fill(dirty_.begin(), dirty_.end(), std::uint8_t(0));
  }
  int samples() const { return samples_; }
  // The 4*S keys of the quad holding tile-local pixel (x, y).
  float* quad(int x, int y) { return keys_.data() + (std::size_t(y >> 1) * quadsX_ + (x >> 1)) * 4 * samples_; }
  const float* quad(int x, int y) const { return keys_.data() + (std::size_t(y >> 1) * quadsX_ + (x >> 1)) * 4 * samples_; }
  // Index of the quad holding tile-local pixel (x, y): row-major over the tile's quads.
  int quadIndex(int x, int y) const { return (y >> 1) * quadsX_ + (x >> 1); }
  float* quadKeys(int index) { return keys_.data() + std::size_t(index) * 4 * samples_; }
  void setQuadMin(int index, float m) { quadMin_[std::size_t(index)] = m; }
  // Sample s of tile-local pixel (x, y).
  float at(int x, int y, int s) const {
    return keys_[(std::size_t(y >> 1) * quadsX_ + (x >> 1)) * 4 * samples_ + 4 * s + 2 * (y & 1) + (x & 1)];
  }
  // The smallest key of the quad holding (x, y), set by whoever writes its keys.
  void setQuadMin(int x, int y, float m) { quadMin_[std::size_t(y >> 1) * quadsX_ + (x >> 1)] = m; }

  // Hierarchical Z of the block holding tile-local pixel (x, y).
  int block(int x, int y) const { return (y / kBlock) * blocksX_ + x / kBlock; }
  void markWritten(int block) { dirty_[block] = 1; }
  // A lower bound of every key of the block; exact (refreshed from its quads) when `refresh`.
  float lowerBound(int block, bool refresh) {
    if (refresh && dirty_[block]) {
      dirty_[block] = 0;
      const int qx = (block % blocksX_) * (kBlock / 2), qy = (block / blocksX_) * (kBlock / 2);
      float m = std::numeric_limits<float>::infinity();
      const int qx1 = std::min(qx + kBlock / 2, quadsX_), qy1 = std::min(qy + kBlock / 2, quadsX_);
      if (qx1 - qx == 4) {
        // A whole block: its 4x4 quad minima as four rows of four, in vector lanes.
        typedef float V4f __attribute__((vector_size(16)));
        V4f lo;
        std::memcpy(&lo, &quadMin_[std::size_t(qy) * quadsX_ + qx], sizeof lo);
        for (int y = qy + 1; y < qy1; ++y) {
          V4f r;
          std::memcpy(&r, &quadMin_[std::size_t(y) * quadsX_ + qx], sizeof r);
          lo = lo < r ? lo : r;
        }
        m = std::min(std::min(lo[0], lo[1]), std::min(lo[2], lo[3]));
      } else {
        for (int y = qy; y < qy1; ++y)
          for (int x = qx; x < qx1; ++x) m = std::min(m, quadMin_[std::size_t(y) * quadsX_ + x]);
      }
      zmin_[block] = m;
    }
    return zmin_[block];
  }
  static constexpr float kClear = -std::numeric_limits<float>::infinity();

private:
  std::vector<float> keys_;
  std::vector<float> quadMin_;
  std::vector<float> zmin_;
  std::vector<std::uint8_t> dirty_;
  int samples_ = 1, quadsX_ = 0, blocksX_ = 0;
};

}  // namespace lucent::raster
