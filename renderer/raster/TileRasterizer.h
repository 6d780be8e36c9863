#pragma once
// The sort-middle core of the pipeline, shared by the colour passes and the shadow maps:
//   geometry(): clip-space vertices -> homogeneous clipping -> setup -> binning into 64x64 tiles,
//               in fixed chunks of triangles processed in parallel;
//   rasterize(): every tile on one thread (the tile owns its pixels: no races, no atomics), its
//               triangles in submission order (chunk by chunk), edge functions per sample over the
//               triangle's bounding box in 2x2 quads, per-sample depth test, then a Shader callback per
//               quad with the perspective-correct barycentrics of the four pixels (helper pixels
//               included, for derivatives).
// Results do not depend on the thread count: each pixel is written by one tile task in a fixed order.
// All buffers are sized on the first use and reused afterwards.
#include <tbb/blocked_range.h>
#include <tbb/parallel_for.h>
#include <tbb/task_arena.h>

#include <atomic>
#include <cstdint>
#include <vector>

#include "renderer/core/Counters.h"
#include "renderer/core/StopToken.h"
#include "renderer/raster/Clipper.h"
#include "renderer/raster/DepthBuffer.h"
#include "renderer/raster/SamplePattern.h"
#include "renderer/raster/TriangleSetup.h"

namespace lucent::raster {

inline constexpr int kTileSize = 64;
inline constexpr std::size_t kChunkTriangles = 8192;

// What a shader sees of one 2x2 quad.
struct Quad {
  int x = 0, y = 0;            // pixel of the quad's top-left corner (even coordinates)
  std::uint32_t mask[4] = {};  // samples of pixel i = 2*dy + dx that passed the depth test (and are written)
  Vec3 bary[4];                // barycentrics in the original triangle at each pixel's shading point
  bool valid[4] = {};          // bary is finite (a helper pixel beyond the horizon is not)
  const SetupTriangle* tri = nullptr;
};

struct TileContext {
  int tile = 0;
  int x0 = 0, y0 = 0, x1 = 0, y1 = 0;  // pixel rectangle [x0, x1) x [y0, y1)
  int slot = 0;                        // per-thread scratch index (0 .. slots-1)
  DepthBuffer* depth = nullptr;        // tile-local per-sample keys
  Counters* counters = nullptr;        // the tile's own counters (merged after the pass)
};

struct GeometryInput {
  const Vec4* clip = nullptr;              // clip-space position per vertex
  const std::uint32_t* indices = nullptr;  // 3 per triangle
  std::size_t triangles = 0;
  const std::uint32_t* group = nullptr;      // optional per-triangle group id
  std::uint32_t excludeGroup = 0xffffffffu;  // triangles of this group are skipped (a light's own shape)
  // Perspective views: the near and far view depths, clipped as w planes (see ClipParams). Zero: GL's
  // z planes of the projection matrix.
  float nearW = 0.f, farW = 0.f;
  std::size_t vertices = 0;  // size of `clip`; 0: derived from the indices
};

class TileRasterizer {
public:
  TileRasterizer(int width, int height, int msaa, std::size_t expectedTriangles);

  int width() const { return width_; }
  int height() const { return height_; }
  const SamplePattern& pattern() const { return pattern_; }
  int samples() const { return pattern_.count; }
  int tilesX() const { return tilesX_; }
  int tilesY() const { return tilesY_; }
  int tileCount() const { return tilesX_ * tilesY_; }
  int slots() const { return static_cast<int>(depth_.size()); }
  // Guard band half-extent in NDC, chosen so snapped coordinates stay below 2^15 pixels.
  const ClipParams& clipParams() const { return clipParams_; }

  // Clip, set up and bin. `jitter` (pixels, in [-0.5, 0.5)^2; 0 = the standard pattern) shifts this
  // pass's samples and shading point. Counts triangles_clipped, triangles_culled
  // (including triangles with a non-finite clip vertex: degenerate input is the caller's to count once).
  void geometry(const GeometryInput& in, Vec2 jitter, bool perspectiveDepth, bool cullBackfaces, Counters& counters);

  // Rasterizes the binned triangles. Shader provides:
  //   static constexpr bool kNeedsBary;
  //   void beginTile(TileContext&); void quad(const Quad&, TileContext&); void endTile(TileContext&);
  // Returns false if stopped (the tiles done so far are complete).
  template <class Shader>
  bool rasterize(Shader& shader, Counters& counters, const StopToken* stop = nullptr);

  // The barycentric rows of a clipped triangle (see SetupTriangle::clipRef).
  const Vec3* clipRows(int chunk, std::int32_t ref) const { return chunks_[chunk].clipBary.data() + ref; }

  // Barycentrics of uncovered (helper) pixels of a quad are only needed for derivatives (textures).
  void setHelperPixels(bool on) { helpers_ = on; }
  // Depth test on (default) or off (every covered sample is written, in submission order).
  void setDepthTest(bool on) { depthTest_ = on; }

  // Makes sure every thread of the current arena has a scratch slot (call outside parallel regions).
  void ensureSlots();

private:
  struct Chunk {
    std::vector<SetupTriangle> tris;
    std::vector<Vec3> clipBary;
    std::vector<std::vector<std::uint32_t>> bins;  // per tile: indices into tris, in order
    Counters counters;
  };

  void setJitter(Vec2 jitter);
  template <class Shader>
  void rasterTriangle(const SetupTriangle& t, const Vec3* clipRows, Shader& shader, TileContext& ctx);

  int width_, height_;
  SamplePattern pattern_;
  // This pass's sample positions and shading point, fixed-point offsets from the pixel centre: the
  // standard pattern toroidally shifted by the pass jitter (a Cranley-Patterson rotation within the
  // pixel), so over passes every sample is uniform over the pixel and the average converges to the box
  // filter, while each pass keeps the pattern's stratification.
  int sampleX_[kMaxMsaa] = {}, sampleY_[kMaxMsaa] = {};
  int shadeX_ = 0, shadeY_ = 0;
  Viewport vp_;
  ClipParams clipParams_;
  int tilesX_, tilesY_;
  std::vector<Chunk> chunks_;
  std::size_t activeChunks_ = 0;
  bool depthTest_ = true;
  bool helpers_ = true;
  std::vector<DepthBuffer> depth_;
  std::vector<ScreenVertex> screen_;  // per vertex, valid where code_ == 0
  std::vector<std::uint8_t> code_;    // per vertex outcode
  std::vector<Counters> tileCounters_;
};

// ---------------------------------------------------------------------------------------------------

template <class Shader>
bool TileRasterizer::rasterize(Shader& shader, Counters& counters, const StopToken* stop) {
  ensureSlots();
  std::atomic<bool> stopped{false};
  const int n = tileCount();
  tbb::parallel_for(tbb::blocked_range<int>(0, n, 1), [&](const tbb::blocked_range<int>& r) {
    for (int t = r.begin(); t < r.end(); ++t) {
      Counters& local = tileCounters_[t];
      local = Counters{};
      if (stop && stop->stopRequested()) {
        stopped.store(true, std::memory_order_relaxed);
        continue;
      }
      TileContext ctx;
      ctx.tile = t;
      ctx.x0 = (t % tilesX_) * kTileSize;
      ctx.y0 = (t / tilesX_) * kTileSize;
      ctx.x1 = std::min(ctx.x0 + kTileSize, width_);
      ctx.y1 = std::min(ctx.y0 + kTileSize, height_);
      ctx.slot = tbb::this_task_arena::current_thread_index();
      ctx.depth = &depth_[ctx.slot];
      ctx.depth->clear();
      ctx.counters = &local;
      shader.beginTile(ctx);
      for (std::size_t c = 0; c < activeChunks_; ++c) {
        const Chunk& ch = chunks_[c];
        for (std::uint32_t i : ch.bins[t]) {
          const SetupTriangle& tri = ch.tris[i];
          rasterTriangle(tri, tri.clipRef >= 0 ? ch.clipBary.data() + tri.clipRef : nullptr, shader, ctx);
        }
      }
      shader.endTile(ctx);
    }
  });
  for (int t = 0; t < n; ++t) counters += tileCounters_[t];
  return !stopped.load();
}

template <class Shader>
void TileRasterizer::rasterTriangle(const SetupTriangle& t, const Vec3* clipRows, Shader& shader, TileContext& ctx) {
  const int bx0 = std::max(t.minX, ctx.x0) & ~1;
  const int by0 = std::max(t.minY, ctx.y0) & ~1;
  const int bx1 = std::min(t.maxX, ctx.x1 - 1);
  const int by1 = std::min(t.maxY, ctx.y1 - 1);
  if (bx0 > bx1 || by0 > by1) return;

  // Edge i is opposite vertex i: E_i(p) = A_i p.x + B_i p.y + C_i >= 0 inside (area > 0 after setup).
  std::int64_t A[3], B[3], C[3], bias[3];
  for (int i = 0; i < 3; ++i) {
    const int a = (i + 1) % 3, b = (i + 2) % 3;
    const std::int64_t dx = std::int64_t(t.x[b]) - t.x[a], dy = std::int64_t(t.y[b]) - t.y[a];
    A[i] = -dy;
    B[i] = dx;
    C[i] = dy * t.x[a] - dx * t.y[a];
    // Top-left rule: a sample exactly on an edge belongs to the triangle only if the edge is a top edge
    // (horizontal, interior below) or a left edge (interior to its right), so shared edges are covered
    // exactly once.
    const bool topLeft = dy < 0 || (dy == 0 && dx > 0);
    bias[i] = topLeft ? 0 : -1;
  }
  const double area = double(C[0] + A[0] * std::int64_t(t.x[0]) + B[0] * std::int64_t(t.y[0]));
  const double invArea = 1.0 / area;

  // Depth plane in fixed-point units, anchored at the tile-local box origin (in double) so the float
  // evaluation below only adds small increments.
  const double kA = (double(t.key[0]) * A[0] + double(t.key[1]) * A[1] + double(t.key[2]) * A[2]) * invArea;
  const double kB = (double(t.key[0]) * B[0] + double(t.key[1]) * B[1] + double(t.key[2]) * B[2]) * invArea;
  const std::int64_t ox = std::int64_t(bx0) * kSubPixel + kSubPixel / 2;
  const std::int64_t oy = std::int64_t(by0) * kSubPixel + kSubPixel / 2;
  const float kOrigin = static_cast<float>(t.key[0] + kA * double(ox - t.x[0]) + kB * double(oy - t.y[0]));
  const float fkA = static_cast<float>(kA), fkB = static_cast<float>(kB);

  const int S = pattern_.count;
  std::int64_t sOff[kMaxMsaa][3];
  float sKey[kMaxMsaa];
  for (int s = 0; s < S; ++s) {
    const std::int64_t sx = sampleX_[s], sy = sampleY_[s];
    for (int i = 0; i < 3; ++i) sOff[s][i] = A[i] * sx + B[i] * sy + bias[i];
    sKey[s] = fkA * float(sx) + fkB * float(sy);
  }

  std::int64_t shOff[3];
  for (int i = 0; i < 3; ++i) shOff[i] = A[i] * shadeX_ + B[i] * shadeY_;

  Quad q;
  q.tri = &t;
  // 8x8-pixel blocks with trivial reject (some edge negative over the block's whole sample rectangle)
  // and trivial accept (every edge non-negative there: no per-sample edge test inside).
  constexpr int kBlock = 8;
  for (int byb = by0; byb <= by1; byb += kBlock)
    for (int bxb = bx0; bxb <= bx1; bxb += kBlock) {
      const int bxe = std::min(bxb + kBlock - 1, bx1), bye = std::min(byb + kBlock - 1, by1);
      bool accept = true, reject = false;
      {
        const std::int64_t xlo = std::int64_t(bxb) * kSubPixel + kSubPixel / 2 + vp_.sampleMinX;
        const std::int64_t xhi = std::int64_t(bxe) * kSubPixel + kSubPixel / 2 + vp_.sampleMaxX;
        const std::int64_t ylo = std::int64_t(byb) * kSubPixel + kSubPixel / 2 + vp_.sampleMinY;
        const std::int64_t yhi = std::int64_t(bye) * kSubPixel + kSubPixel / 2 + vp_.sampleMaxY;
        for (int i = 0; i < 3; ++i) {
          const std::int64_t ax0 = A[i] * xlo, ax1 = A[i] * xhi, by0e = B[i] * ylo, by1e = B[i] * yhi;
          const std::int64_t base = C[i] + bias[i];
          if (base + std::max(ax0, ax1) + std::max(by0e, by1e) < 0) reject = true;
          if (base + std::min(ax0, ax1) + std::min(by0e, by1e) < 0) accept = false;
        }
      }
      if (reject) continue;
      for (int qy = byb; qy <= bye; qy += 2) {
        for (int qx = bxb; qx <= bxe; qx += 2) {
          std::int64_t ec[4][3];
          bool any = false;
          for (int p = 0; p < 4; ++p) {
            const int X = qx + (p & 1), Y = qy + (p >> 1);
            const std::int64_t cx = std::int64_t(X) * kSubPixel + kSubPixel / 2;
            const std::int64_t cy = std::int64_t(Y) * kSubPixel + kSubPixel / 2;
            for (int i = 0; i < 3; ++i) ec[p][i] = A[i] * cx + B[i] * cy + C[i];
            std::uint32_t m = 0;
            if (X <= bx1 && Y <= by1 && X >= t.minX && Y >= t.minY) {
              float* depth = ctx.depth->pixel(X - ctx.x0, Y - ctx.y0);
              const float kc = kOrigin + fkA * float(cx - ox) + fkB * float(cy - oy);
              for (int s = 0; s < S; ++s) {
                const std::int64_t e0 = ec[p][0] + sOff[s][0], e1 = ec[p][1] + sOff[s][1], e2 = ec[p][2] + sOff[s][2];
                if (!accept && (e0 | e1 | e2) < 0) continue;
                const float k = kc + sKey[s];
                if (k > depth[s] || !depthTest_) {
                  depth[s] = k;
                  m |= 1u << s;
                }
              }
            }
            q.mask[p] = m;
            any |= m != 0;
          }
          if (!any) continue;
          q.x = qx;
          q.y = qy;
          if constexpr (Shader::kNeedsBary) {
            for (int p = 0; p < 4; ++p) {
              if (!q.mask[p] && !helpers_) {
                q.valid[p] = false;
                continue;
              }
              const std::int64_t es[3] = {ec[p][0] + shOff[0], ec[p][1] + shOff[1], ec[p][2] + shOff[2]};
              // Float is enough here: the edge values are exact integers, and a relative error of 1e-7 in
              // a barycentric is far below what any attribute can show.
              float b0 = float(es[0]) * t.invW[0], b1 = float(es[1]) * t.invW[1], b2 = float(es[2]) * t.invW[2];
              float sum = b0 + b1 + b2;
              // Attributes are evaluated at the shading point even where it lies outside the triangle (a
              // covered sample elsewhere in the pixel; as GPUs do without `centroid`), so both triangles of a
              // shared edge evaluate the same surface point and no seam appears. Only where that would
              // extrapolate wildly (behind the horizon, or more than one triangle away) does a covered pixel
              // fall back to its first covered sample. (The 1/area factor cancels in the normalization,
              // provided the sign is kept: area > 0 after setup.)
              const bool wild = !(sum > 0.f) || b0 < -sum || b1 < -sum || b2 < -sum;
              if (q.mask[p] && wild && (es[0] < 0 || es[1] < 0 || es[2] < 0)) {
                int s = 0;
                while (!(q.mask[p] >> s & 1u)) ++s;
                b0 = float(ec[p][0] + sOff[s][0] - bias[0]) * t.invW[0];
                b1 = float(ec[p][1] + sOff[s][1] - bias[1]) * t.invW[1];
                b2 = float(ec[p][2] + sOff[s][2] - bias[2]) * t.invW[2];
                sum = b0 + b1 + b2;
              }
              if (!(sum > 0.f) || !std::isfinite(sum)) {
                q.valid[p] = false;
                q.bary[p] = Vec3(1.f / 3.f);
                continue;
              }
              const float inv = 1.f / sum;
              b0 *= inv, b1 *= inv, b2 *= inv;
              q.valid[p] = true;
              if (clipRows) {
                q.bary[p] = b0 * clipRows[0] + b1 * clipRows[1] + b2 * clipRows[2];
              } else if (t.swapped) {
                q.bary[p] = Vec3(b0, b2, b1);
              } else {
                q.bary[p] = Vec3(b0, b1, b2);
              }
            }
          }
          shader.quad(q, ctx);
        }
      }
    }
}

}  // namespace lucent::raster
