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
#include <cmath>
#include <cstring>
#include <limits>
#include <cstdint>
#include <utility>
#include <vector>

#include "renderer/core/Counters.h"
#include "renderer/core/StopToken.h"
#include "renderer/core/Timer.h"  // threadCpuNs: the tile stage is timed in thread CPU
#include "renderer/raster/Clipper.h"
#include "renderer/raster/DepthBuffer.h"
#include "renderer/raster/SamplePattern.h"
#include "renderer/raster/TriangleSetup.h"

namespace lucent::raster {

inline constexpr int kTileSize = 64;
inline constexpr std::size_t kChunkTriangles = 8192;

namespace detail {

// Four lanes of a 2x2 quad (lane p = pixel 2*dy + dx), as GCC/Clang vector extensions: plain SSE2 on any
// x86-64 (and NEON or scalar code elsewhere), no -march needed.
typedef float V4f __attribute__((vector_size(16)));
typedef std::int32_t V4i __attribute__((vector_size(16)));
typedef std::int64_t V4l __attribute__((vector_size(32)));

}  // namespace detail

// What a shader sees of one 2x2 quad.
struct Quad {
  int x = 0, y = 0;            // pixel of the quad's top-left corner (even coordinates)
  int index = 0;               // the quad's index in the tile (DepthBuffer::quadIndex; quad-major buffers)
  std::uint32_t mask[4] = {};  // samples of pixel i = 2*dy + dx that passed the depth test (and are written)
  unsigned covered = 0;        // bit p: mask[p] != 0 (the pixels to shade)
  // Lane shaders (those with a triangle() hook, see TileRasterizer::rasterize): the samples written,
  // per sample index (lane p all ones where sample s of pixel p was written), and the perspective-correct
  // barycentrics at the four shading points in the *set-up* triangle's vertex order (SetupTriangle:
  // swapped, clipped), normalized; meaningful in covered lanes only.
  detail::V4i won[kMaxMsaa] = {};
  detail::V4f b[3] = {};
  // Shaders with kNeedsBary: barycentrics in the original triangle at each pixel's shading point.
  Vec3 bary[4];
  bool valid[4] = {};          // bary is finite (a helper pixel beyond the horizon is not)
  // The same barycentrics per component over the four pixels (w[j][p] = bary[p][j]), for shaders that
  // work on the whole quad at once; lanes that are not valid hold 1/3.
  alignas(16) float w[3][4] = {};
  const SetupTriangle* tri = nullptr;
};

struct TileContext {
  int tile = 0;
  int x0 = 0, y0 = 0, x1 = 0, y1 = 0;  // pixel rectangle [x0, x1) x [y0, y1)
  int slot = 0;                        // per-thread scratch index (0 .. slots-1)
  DepthBuffer* depth = nullptr;        // tile-local per-sample keys
  Counters* counters = nullptr;        // the tile's own counters (merged after the pass)
  float* color = nullptr;              // the shader's tile colour target, if it sets one in beginTile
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
  // The clip-space vertices (and the clip planes, the viewport, the depth convention) are those of the
  // previous geometry() call: their outcodes and screen positions are reused (they do not depend on the
  // pass jitter, which moves the samples, not the vertices).
  bool verticesUnchanged = false;
};

// CPU time of the tile stage, summed over the tiles (so over the threads), milliseconds.
struct TileTimes {
  double rasterMs = 0;   // rasterization and shading (beginTile and the triangles)
  double resolveMs = 0;  // endTile: the resolve into the film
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
  //   void beginTile(TileContext&); void endTile(TileContext&); and either
  //   - static constexpr bool kNeedsBary; void quad(const Quad&, TileContext&): Quad::mask, and with
  //     kNeedsBary Quad::bary / w / valid in the original triangle (helper pixels included when enabled);
  //   - or a lane shader (kNeedsBary false): State triangle(const SetupTriangle&, const Vec3* clipRows, TileContext&), called
  //     once per triangle before its first shaded quad (per-triangle work: attributes mapped to the set-up
  //     vertices), and void quad(const Quad&, State&, TileContext&) with Quad::mask, covered, won and b.
  // and optionally (not with a lane shader), for cut-outs (alpha test):
  //   bool anyAlphaTested() const;                    // once per pass; false: no test at all
  //   bool alphaTested(const SetupTriangle&) const;  // once per triangle and tile
  //   unsigned alphaKeep(const Quad&, TileContext&);  // bit p: pixel p of the quad is covered
  // For an alpha-tested triangle the depth test runs first without writing; the barycentrics are
  // computed (whatever kNeedsBary says), alphaKeep kills the pixels the material does not cover, and
  // only the surviving samples write depth (and reach quad()): a fragment kill before the depth write.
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

  const TileTimes& lastTileTimes() const { return tileTimes_; }

private:
  struct Chunk {
    std::vector<SetupTriangle> tris;
    std::vector<Vec3> clipBary;
    std::vector<std::vector<std::uint32_t>> bins;  // per tile: indices into tris, in order
    Counters counters;
  };

  void setJitter(Vec2 jitter);
  // The edge functions of a triangle and its box clipped to the tile (pixels, the first one even).
  struct TriangleEdges {
    std::int64_t A[3], B[3], C[3], bias[3];
    int bx0, by0, bx1, by1;
  };
  // kMayAlpha: the shader has alpha-tested triangles this pass (else the alpha check is compiled out).
  template <bool kMayAlpha, class Shader>
  bool rasterizeTiles(Shader& shader, Counters& counters, const StopToken* stop);
  template <bool kMayAlpha, class Shader>
  void rasterTriangle(const SetupTriangle& t, const Vec3* clipRows, Shader& shader, TileContext& ctx);
  // E: the lane type of the edge values (32 bits where they fit, else 64); S: the samples per pixel;
  // kAlpha: the triangle is alpha-tested (see rasterize()).
  template <class E, int S, bool kAlpha, class Shader>
  void rasterEdges(const SetupTriangle& t, const TriangleEdges& g, const Vec3* clipRows, Shader& shader,
                   TileContext& ctx);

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
  std::vector<std::int64_t> tileNs_;  // per tile: raster and resolve nanoseconds (2 entries)
  TileTimes tileTimes_;
  std::size_t projectedVertices_ = 0;  // screen_/code_ hold this many vertices of the last geometry()
};

// ---------------------------------------------------------------------------------------------------

template <class Shader>
bool TileRasterizer::rasterize(Shader& shader, Counters& counters, const StopToken* stop) {
  if constexpr (requires { shader.anyAlphaTested(); })
    if (shader.anyAlphaTested()) return rasterizeTiles<true>(shader, counters, stop);
  return rasterizeTiles<false>(shader, counters, stop);
}

template <bool kMayAlpha, class Shader>
bool TileRasterizer::rasterizeTiles(Shader& shader, Counters& counters, const StopToken* stop) {
  ensureSlots();
  std::atomic<bool> stopped{false};
  const int n = tileCount();
  tbb::parallel_for(tbb::blocked_range<int>(0, n, 1), [&](const tbb::blocked_range<int>& r) {
    for (int t = r.begin(); t < r.end(); ++t) {
      Counters& local = tileCounters_[t];
      local = Counters{};
      tileNs_[2 * t] = tileNs_[2 * t + 1] = 0;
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
      const std::int64_t t0 = threadCpuNs();
      shader.beginTile(ctx);
      for (std::size_t c = 0; c < activeChunks_; ++c) {
        const Chunk& ch = chunks_[c];
        for (std::uint32_t i : ch.bins[t]) {
          const SetupTriangle& tri = ch.tris[i];
          rasterTriangle<kMayAlpha>(tri, tri.clipRef >= 0 ? ch.clipBary.data() + tri.clipRef : nullptr, shader, ctx);
        }
      }
      const std::int64_t t1 = threadCpuNs();
      shader.endTile(ctx);
      const std::int64_t t2 = threadCpuNs();
      tileNs_[2 * t] = t1 - t0;
      tileNs_[2 * t + 1] = t2 - t1;
    }
  });
  tileTimes_ = TileTimes{};
  for (int t = 0; t < n; ++t) {
    counters += tileCounters_[t];
    tileTimes_.rasterMs += double(tileNs_[2 * t]) * 1e-6;
    tileTimes_.resolveMs += double(tileNs_[2 * t + 1]) * 1e-6;
  }
  return !stopped.load();
}

namespace detail {

template <class T>
struct Lanes;
template <>
struct Lanes<std::int32_t> {
  using type = V4i;
};
template <>
struct Lanes<std::int64_t> {
  using type = V4l;
};
template <class T>
using V4 = typename Lanes<T>::type;

inline V4f splatf(float v) { return V4f{v, v, v, v}; }
inline V4f minf(const V4f& a, const V4f& b) { return a < b ? a : b; }
// Lanes of v in the order of idx (each 0..3).
inline V4f shuffle(const V4f& v, const V4i& idx) {
#if defined(__clang__)
  return V4f{v[idx[0]], v[idx[1]], v[idx[2]], v[idx[3]]};
#else
  return __builtin_shuffle(v, idx);
#endif
}

// The per-triangle state of a lane shader (what its triangle() returns; int for other shaders).
template <class Shader, bool kLanes>
struct LaneState {
  using type = int;
};
template <class Shader>
struct LaneState<Shader, true> {
  using type = decltype(std::declval<Shader&>().triangle(std::declval<const SetupTriangle&>(), std::declval<const Vec3*>(),
                                                         std::declval<TileContext&>()));
};

// Lanes whose three edge values are all >= 0 (inside, the top-left bias already in), as a 32-bit mask.
inline V4i inside(const V4i& e0, const V4i& e1, const V4i& e2) {
  return (e0 | e1 | e2) >= 0;
}
inline V4i inside(const V4l& e0, const V4l& e1, const V4l& e2) {
  const V4l o = e0 | e1 | e2;
  return V4i{-std::int32_t(o[0] >= 0), -std::int32_t(o[1] >= 0), -std::int32_t(o[2] >= 0), -std::int32_t(o[3] >= 0)};
}
// Bit p set where lane p is set (all ones).
inline unsigned bits(const V4i& m) {
#if defined(__SSE2__)
  return unsigned(__builtin_ia32_movmskps((V4f)m));
#else
  return unsigned(m[0] & 1) | unsigned(m[1] & 2) | unsigned(m[2] & 4) | unsigned(m[3] & 8);
#endif
}
inline V4f loadf(const float* p) {
  V4f v;
  std::memcpy(&v, p, sizeof v);
  return v;
}
inline void storef(float* p, const V4f& v) { std::memcpy(p, &v, sizeof v); }

}  // namespace detail

template <bool kMayAlpha, class Shader>
void TileRasterizer::rasterTriangle(const SetupTriangle& t, const Vec3* clipRows, Shader& shader, TileContext& ctx) {
  const int bx0 = std::max(t.minX, ctx.x0) & ~1;
  const int by0 = std::max(t.minY, ctx.y0) & ~1;
  const int bx1 = std::min(t.maxX, ctx.x1 - 1);
  const int by1 = std::min(t.maxY, ctx.y1 - 1);
  if (bx0 > bx1 || by0 > by1) return;

  // Edge i is opposite vertex i: E_i(p) = A_i p.x + B_i p.y + C_i >= 0 inside (area > 0 after setup).
  TriangleEdges g;
  for (int i = 0; i < 3; ++i) {
    const int a = (i + 1) % 3, b = (i + 2) % 3;
    const std::int64_t dx = std::int64_t(t.x[b]) - t.x[a], dy = std::int64_t(t.y[b]) - t.y[a];
    g.A[i] = -dy;
    g.B[i] = dx;
    g.C[i] = dy * t.x[a] - dx * t.y[a];
    // Top-left rule: a sample exactly on an edge belongs to the triangle only if the edge is a top edge
    // (horizontal, interior below) or a left edge (interior to its right), so shared edges are covered
    // exactly once.
    const bool topLeft = dy < 0 || (dy == 0 && dx > 0);
    g.bias[i] = topLeft ? 0 : -1;
  }
  g.bx0 = bx0, g.by0 = by0, g.bx1 = bx1, g.by1 = by1;
  // Edge values over the box (all samples, the shading point, one quad of margin) fit in 32 bits for
  // all but large triangles: those take the same code with 64-bit lanes. Integer arithmetic is exact,
  // so both give the same coverage.
  const std::int64_t w = std::int64_t(bx1 - bx0 + 4) * kSubPixel, h = std::int64_t(by1 - by0 + 4) * kSubPixel;
  const std::int64_t cx0 = std::int64_t(bx0 - 1) * kSubPixel, cy0 = std::int64_t(by0 - 1) * kSubPixel;
  bool small = true;
  for (int i = 0; i < 3; ++i) {
    const std::int64_t e = g.A[i] * cx0 + g.B[i] * cy0 + g.C[i];
    const std::int64_t bound = (e < 0 ? -e : e) + (g.A[i] < 0 ? -g.A[i] : g.A[i]) * w + (g.B[i] < 0 ? -g.B[i] : g.B[i]) * h;
    small &= bound < (std::int64_t(1) << 30);
  }
  // The sample count as a constant: the per-sample loops unroll.
  auto run = [&]<class E, bool kAlpha>() {
    switch (pattern_.count) {
      case 1: rasterEdges<E, 1, kAlpha>(t, g, clipRows, shader, ctx); break;
      case 4: rasterEdges<E, 4, kAlpha>(t, g, clipRows, shader, ctx); break;
      default: rasterEdges<E, kMaxMsaa, kAlpha>(t, g, clipRows, shader, ctx); break;
    }
  };
  if constexpr (kMayAlpha) {
    if (shader.alphaTested(t)) {
      if (small)
        run.template operator()<std::int32_t, true>();
      else
        run.template operator()<std::int64_t, true>();
      return;
    }
  }
  if (small)
    run.template operator()<std::int32_t, false>();
  else
    run.template operator()<std::int64_t, false>();
}

template <class E, int S, bool kAlpha, class Shader>
void TileRasterizer::rasterEdges(const SetupTriangle& t, const TriangleEdges& g, const Vec3* clipRows, Shader& shader,
                                 TileContext& ctx) {
  using namespace detail;
  using VE = V4<E>;
  constexpr bool kLanes = requires(Shader& sh, const SetupTriangle& tr, const Vec3* rows, TileContext& c) {
    sh.triangle(tr, rows, c);
  };
  static_assert(!(kAlpha && kLanes), "a lane shader has no alpha test");
  const std::int64_t *A = g.A, *B = g.B, *C = g.C, *bias = g.bias;
  const int bx0 = g.bx0, by0 = g.by0, bx1 = g.bx1, by1 = g.by1;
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

  static_assert(S >= 1 && S <= kMaxMsaa);
  // Per sample index s, the four pixels' offsets from the quad's first pixel centre: edge values and
  // depth increments (lane p = 2*dy + dx).
  VE pix[3];  // edge increments from the quad's first pixel to pixel p
  for (int i = 0; i < 3; ++i) {
    const E a = E(A[i] * kSubPixel), b = E(B[i] * kSubPixel);
    pix[i] = VE{0, a, b, E(a + b)};
  }
  VE lane[S][3];
  V4f laneKey[S];
  float maxSKey = 0.f;
  for (int s = 0; s < S; ++s) {
    const std::int64_t sx = sampleX_[s], sy = sampleY_[s];
    for (int i = 0; i < 3; ++i) {
      const E off = E(A[i] * sx + B[i] * sy + bias[i]);
      lane[s][i] = pix[i] + VE{off, off, off, off};
    }
    const float k = fkA * float(sx) + fkB * float(sy);
    laneKey[s] = splatf(k);
    maxSKey = std::max(maxSKey, std::abs(k));
  }
  VE shLane[3];
  for (int i = 0; i < 3; ++i) {
    const E off = E(A[i] * shadeX_ + B[i] * shadeY_);
    shLane[i] = pix[i] + VE{off, off, off, off};
  }
  const V4f pixDx{0.f, float(kSubPixel), 0.f, float(kSubPixel)}, pixDy{0.f, 0.f, float(kSubPixel), float(kSubPixel)};
  const V4f invW0 = splatf(t.invW[0]), invW1 = splatf(t.invW[1]), invW2 = splatf(t.invW[2]);

  // Hierarchical Z: no covered sample of this triangle lies nearer than its nearest vertex (the plane
  // is a convex combination of the vertex keys inside the triangle), so a block whose farthest key is at
  // least that (plus the float evaluation error of the keys below) cannot take any of its samples.
  const bool depthTest = depthTest_;
  const bool hiZ = depthTest;
  float triMax = std::max({t.key[0], t.key[1], t.key[2]});
  {
    const float range = float(kTileSize * kSubPixel);
    triMax += 1e-5f * (std::abs(kOrigin) + std::abs(fkA) * range + std::abs(fkB) * range + maxSKey + std::abs(triMax));
  }
  DepthBuffer& depth = *ctx.depth;
  constexpr int kBlock = DepthBuffer::kBlock;
  // Pixels past the tile's last row or column (only at an odd screen size: tiles start on even pixels)
  // are not the triangle's to cover; pixels outside the triangle's box in x or y hold no covered sample
  // (the box is conservative), so they need no mask.
  const V4i allLanes{-1, -1, -1, -1};
  const V4i col0Only{-1, 0, -1, 0}, row0Only{-1, -1, 0, 0};

  // The lane shader's per-triangle state, made before the first shaded quad (a triangle that the
  // hierarchical Z or the depth test rejects everywhere costs it nothing).
  typename detail::LaneState<Shader, kLanes>::type state{};
  bool haveState = false;

  Quad q;
  q.tri = &t;
  // The quads of the pixels [qx0, bxe] x [qy0, bye] of the box (qx0, qy0 even), row by row; true if a
  // sample was written.
  auto region = [&](int qx0, int qy0, int bxe, int bye) __attribute__((always_inline)) -> bool {
    bool wrote = false;
    // Edge values at the region's first pixel centre (exact, 64-bit), stepped per quad row; in the row, per
    // quad in every lane (the lanes hold the same value; the per-pixel and per-sample offsets are added
    // below).
    const std::int64_t cx = std::int64_t(qx0) * kSubPixel + kSubPixel / 2;
    const std::int64_t cy0 = std::int64_t(qy0) * kSubPixel + kSubPixel / 2;
    std::int64_t erow[3];
    VE stepv[3];
    for (int i = 0; i < 3; ++i) {
      erow[i] = A[i] * cx + B[i] * cy0 + C[i];
      const E st = E(2 * kSubPixel * A[i]);
      stepv[i] = VE{st, st, st, st};
    }
    for (int qy = qy0; qy <= bye; qy += 2) {
      const std::int64_t cy = std::int64_t(qy) * kSubPixel + kSubPixel / 2;
      VE ev[3];
      for (int i = 0; i < 3; ++i) {
        const E e = E(erow[i]);
        ev[i] = VE{e, e, e, e};
        erow[i] += 2 * kSubPixel * B[i];
      }
      const V4i rowMask = qy + 1 < ctx.y1 ? allLanes : row0Only;
      // The last column of the screen when its width is odd: the quad's right pixels lie past it.
      const int oddCol = (ctx.x1 & 1) ? ctx.x1 - 1 : std::numeric_limits<int>::max();
      const V4f fy = splatf(float(cy - oy)) + pixDy;
      const V4f kcy = splatf(fkB) * fy;
      // x offsets of the four pixel centres from the box origin: integers below 2^24, so stepping them in
      // float is exact and gives the same keys as evaluating the plane at each quad.
      V4f fx = splatf(float(cx - ox)) + pixDx;
      const V4f fxStep = splatf(float(2 * kSubPixel));
      int qi = depth.quadIndex(qx0 - ctx.x0, qy - ctx.y0);
      float* keys = depth.quadKeys(qi);
      for (int qx = qx0; qx <= bxe; qx += 2, ++qi, keys += 4 * S, fx += fxStep) {
        const VE e0 = ev[0], e1 = ev[1], e2 = ev[2];
        ev[0] += stepv[0], ev[1] += stepv[1], ev[2] += stepv[2];
        const V4i valid = qx == oddCol ? rowMask & col0Only : rowMask;
        // Coverage first: most quads of a small triangle's box that are not covered at all cost no depth work.
        V4i cov[S];
        V4i anyCov{0, 0, 0, 0};
        for (int s = 0; s < S; ++s) {
          cov[s] = inside(e0 + lane[s][0], e1 + lane[s][1], e2 + lane[s][2]) & valid;
          anyCov |= cov[s];
        }
        if (!bits(anyCov)) continue;
        const V4f kc = (splatf(kOrigin) + splatf(fkA) * fx) + kcy;
        V4i mv{0, 0, 0, 0};  // per pixel: the bits of the samples written
        V4f low = splatf(std::numeric_limits<float>::infinity());
        // Alpha-tested: the samples that passed the depth test and their keys, written only after the kill.
        [[maybe_unused]] V4i passed[kAlpha ? S : 1];
        [[maybe_unused]] V4f passedKey[kAlpha ? S : 1];
        for (int s = 0; s < S; ++s) {
          V4f d = loadf(keys + 4 * s);
          V4i wm = cov[s];
          if constexpr (kAlpha) {
            passed[s] = V4i{0, 0, 0, 0};
            passedKey[s] = d;
          }
          if (S == 1 || bits(wm)) {
            const V4f k = kc + laneKey[s];
            if (depthTest) wm &= k > d;
            if constexpr (kAlpha) {
              passed[s] = wm;
              passedKey[s] = k;
            } else {
              d = wm ? k : d;
              storef(keys + 4 * s, d);
            }
            mv |= wm & std::int32_t(1u << s);
          }
          if constexpr (kLanes) q.won[s] = wm;
          low = minf(low, d);
        }
        const unsigned covered = bits(mv != 0);
        if (!covered) continue;
        if constexpr (!kAlpha) {
          low = minf(low, shuffle(low, V4i{2, 3, 0, 1}));
          depth.setQuadMin(qi, minf(low, shuffle(low, V4i{1, 0, 3, 2}))[0]);
          wrote = true;
        }
        q.x = qx;
        q.y = qy;
        q.index = qi;
        q.covered = covered;
        std::memcpy(q.mask, &mv, sizeof q.mask);
        if constexpr (kLanes || Shader::kNeedsBary || kAlpha) {
          // Float is enough here: the edge values are exact integers, and a relative error of 1e-7 in
          // a barycentric is far below what any attribute can show.
          V4f b0v = __builtin_convertvector(e0 + shLane[0], V4f) * invW0;
          V4f b1v = __builtin_convertvector(e1 + shLane[1], V4f) * invW1;
          V4f b2v = __builtin_convertvector(e2 + shLane[2], V4f) * invW2;
          V4f sumv = b0v + b1v + b2v;
          const V4i coveredLanes = mv != 0;
          // Attributes are evaluated at the shading point even where it lies outside the triangle (a
          // covered sample elsewhere in the pixel; as GPUs do without `centroid`), so both triangles of a
          // shared edge evaluate the same surface point and no seam appears. Only where that would
          // extrapolate wildly (behind the horizon, or more than one triangle away) does a covered pixel
          // fall back to its first covered sample. (The 1/area factor cancels in the normalization,
          // provided the sign is kept: area > 0 after setup.) With one sample the shading point is the
          // sample, inside the triangle wherever it is covered.
          if constexpr (S > 1) {
            const V4i wild = ~(sumv > 0.f) | (b0v < -sumv) | (b1v < -sumv) | (b2v < -sumv);
            if (const unsigned wl = bits(wild & coveredLanes)) {
              for (int p = 0; p < 4; ++p) {
                if (!(wl >> p & 1u)) continue;
                const E eq[3] = {e0[0], e1[0], e2[0]};
                const std::int64_t es[3] = {std::int64_t(eq[0]) + std::int64_t(shLane[0][p]),
                                            std::int64_t(eq[1]) + std::int64_t(shLane[1][p]),
                                            std::int64_t(eq[2]) + std::int64_t(shLane[2][p])};
                if (es[0] >= 0 && es[1] >= 0 && es[2] >= 0) continue;
                int s = 0;
                while (!(q.mask[p] >> s & 1u)) ++s;
                b0v[p] = float(std::int64_t(eq[0]) + std::int64_t(lane[s][0][p]) - bias[0]) * t.invW[0];
                b1v[p] = float(std::int64_t(eq[1]) + std::int64_t(lane[s][1][p]) - bias[1]) * t.invW[1];
                b2v[p] = float(std::int64_t(eq[2]) + std::int64_t(lane[s][2][p]) - bias[2]) * t.invW[2];
                sumv[p] = b0v[p] + b1v[p] + b2v[p];
              }
            }
          }
          const V4f inv = splatf(1.f) / sumv;
          b0v *= inv, b1v *= inv, b2v *= inv;
          if constexpr (kLanes) {
            // Covered lanes have a positive finite sum (their shading point, or the sample it fell back
            // to, is inside the triangle); the others are not written.
            q.b[0] = b0v, q.b[1] = b1v, q.b[2] = b2v;
            if (!haveState) {
              state = shader.triangle(t, clipRows, ctx);
              haveState = true;
            }
            shader.quad(q, state, ctx);
            continue;
          } else {
            const V4i need = helpers_ ? allLanes : coveredLanes;
            const V4i ok = need & (sumv > 0.f) & (sumv < std::numeric_limits<float>::infinity());
            V4f w0, w1, w2;
            if (clipRows) {
              w0 = (b0v * clipRows[0].x + b1v * clipRows[1].x) + b2v * clipRows[2].x;
              w1 = (b0v * clipRows[0].y + b1v * clipRows[1].y) + b2v * clipRows[2].y;
              w2 = (b0v * clipRows[0].z + b1v * clipRows[1].z) + b2v * clipRows[2].z;
            } else if (t.swapped) {
              w0 = b0v, w1 = b2v, w2 = b1v;
            } else {
              w0 = b0v, w1 = b1v, w2 = b2v;
            }
            const V4f third = splatf(1.f / 3.f);
            w0 = ok ? w0 : third, w1 = ok ? w1 : third, w2 = ok ? w2 : third;
            storef(q.w[0], w0), storef(q.w[1], w1), storef(q.w[2], w2);
            for (int p = 0; p < 4; ++p) {
              q.valid[p] = ok[p] != 0;
              q.bary[p] = Vec3(w0[p], w1[p], w2[p]);
            }
          }
        }
        if constexpr (kAlpha) {
          // The fragment kill, then the depth writes of the samples that survive it.
          const unsigned keep = shader.alphaKeep(q, ctx);
          const V4i keepLanes{-std::int32_t(keep & 1u), -std::int32_t((keep >> 1) & 1u),
                              -std::int32_t((keep >> 2) & 1u), -std::int32_t((keep >> 3) & 1u)};
          mv = V4i{0, 0, 0, 0};
          low = splatf(std::numeric_limits<float>::infinity());
          for (int s = 0; s < S; ++s) {
            V4f d = loadf(keys + 4 * s);
            const V4i wm = passed[s] & keepLanes;
            if (bits(wm)) {
              d = wm ? passedKey[s] : d;
              storef(keys + 4 * s, d);
              mv |= wm & std::int32_t(1u << s);
            }
            low = minf(low, d);
          }
          const unsigned kept = bits(mv != 0);
          if (!kept) continue;
          low = minf(low, shuffle(low, V4i{2, 3, 0, 1}));
          depth.setQuadMin(qi, minf(low, shuffle(low, V4i{1, 0, 3, 2}))[0]);
          wrote = true;
          q.covered = kept;
          std::memcpy(q.mask, &mv, sizeof q.mask);
        }
        if constexpr (!kLanes) shader.quad(q, ctx);
      }
    }
    return wrote;
  };

  const int bxFirst = ctx.x0 + (bx0 - ctx.x0) / kBlock * kBlock, byFirst = ctx.y0 + (by0 - ctx.y0) / kBlock * kBlock;
  if (bx1 - bxFirst < 2 * kBlock && by1 - byFirst < 2 * kBlock) {
    // A small box (at most 2x2 blocks: most triangles of a dense mesh) in one sweep, after the hierarchical
    // Z test of the whole triangle against the blocks it overlaps; they are all marked written when it
    // wrote a sample (a block marked without need only refreshes its bound once more).
    int blks[4], n = 0;
    bool live = !hiZ;
    for (int byb = byFirst; byb <= by1; byb += kBlock)
      for (int bxb = bxFirst; bxb <= bx1; bxb += kBlock) {
        const int blk = depth.block(bxb - ctx.x0, byb - ctx.y0);
        blks[n++] = blk;
        if (!live && triMax > depth.lowerBound(blk, false) && triMax > depth.lowerBound(blk, true)) live = true;
      }
    if (!live) return;
    if (region(bx0, by0, bx1, by1))
      for (int k = 0; k < n; ++k) depth.markWritten(blks[k]);
    return;
  }
  // 8x8-pixel blocks aligned to the tile (those of the hierarchical Z), with a trivial reject (some
  // edge negative over the block's whole sample rectangle) when the box spans several.
  for (int byb = byFirst; byb <= by1; byb += kBlock)
    for (int bxb = bxFirst; bxb <= bx1; bxb += kBlock) {
      const int qx0 = std::max(bxb, bx0), qy0 = std::max(byb, by0);
      const int bxe = std::min(bxb + kBlock - 1, bx1), bye = std::min(byb + kBlock - 1, by1);
      {  // the box spans several blocks here
        const std::int64_t xlo = std::int64_t(qx0) * kSubPixel + kSubPixel / 2 + vp_.sampleMinX;
        const std::int64_t xhi = std::int64_t(bxe) * kSubPixel + kSubPixel / 2 + vp_.sampleMaxX;
        const std::int64_t ylo = std::int64_t(qy0) * kSubPixel + kSubPixel / 2 + vp_.sampleMinY;
        const std::int64_t yhi = std::int64_t(bye) * kSubPixel + kSubPixel / 2 + vp_.sampleMaxY;
        bool reject = false;
        for (int i = 0; i < 3; ++i) {
          const std::int64_t ax0 = A[i] * xlo, ax1 = A[i] * xhi, by0e = B[i] * ylo, by1e = B[i] * yhi;
          if (C[i] + bias[i] + std::max(ax0, ax1) + std::max(by0e, by1e) < 0) reject = true;
        }
        if (reject) continue;
      }
      const int blk = depth.block(bxb - ctx.x0, byb - ctx.y0);
      if (hiZ && (!(triMax > depth.lowerBound(blk, false)) || !(triMax > depth.lowerBound(blk, true)))) continue;
      if (region(qx0, qy0, bxe, bye)) depth.markWritten(blk);
    }
}

}  // namespace lucent::raster
