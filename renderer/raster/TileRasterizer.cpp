#include "renderer/raster/TileRasterizer.h"

#include <algorithm>
#include <cmath>

namespace lucent::raster {

TileRasterizer::TileRasterizer(int width, int height, int msaa, std::size_t expectedTriangles)
    : width_(std::max(1, width)), height_(std::max(1, height)), pattern_(SamplePattern::make(msaa)) {
  tilesX_ = (width_ + kTileSize - 1) / kTileSize;
  tilesY_ = (height_ + kTileSize - 1) / kTileSize;
  vp_.width = width_;
  vp_.height = height_;
  setJitter(Vec2(0.f));
  // Snapped coordinates stay within +-2^15 pixels (plus the jitter): edge-function products then fit
  // comfortably in 64 bits (2^24 * 2^24).
  constexpr double kMaxPixels = 32768.0;
  clipParams_.guardX = static_cast<float>(std::max(1.0, 2.0 * kMaxPixels / width_ - 1.0));
  clipParams_.guardY = static_cast<float>(std::max(1.0, 2.0 * kMaxPixels / height_ - 1.0));
  const std::size_t nChunks = std::max<std::size_t>(1, (expectedTriangles + kChunkTriangles - 1) / kChunkTriangles);
  chunks_.resize(nChunks);
  for (Chunk& c : chunks_) {
    c.bins.resize(tileCount());
    c.tris.reserve(std::min(expectedTriangles, kChunkTriangles) + 16);
  }
  tileCounters_.resize(tileCount());
  tileNs_.resize(2 * std::size_t(tileCount()));
  ensureSlots();
}

void TileRasterizer::ensureSlots() {
  const int want = std::max(1, tbb::this_task_arena::max_concurrency());
  while (static_cast<int>(depth_.size()) < want) depth_.emplace_back(kTileSize, pattern_.count);
}

void TileRasterizer::setJitter(Vec2 jitter) {
  // wrap(x) in [-0.5, 0.5): the offset stays inside the pixel.
  auto fixedWrapped = [](double x) {
    x -= std::floor(x + 0.5);
    return std::clamp(int(std::lround(x * kSubPixel)), -kSubPixel / 2, kSubPixel / 2 - 1);
  };
  vp_.sampleMinX = vp_.sampleMinY = kSubPixel;
  vp_.sampleMaxX = vp_.sampleMaxY = -kSubPixel;
  for (int s = 0; s < pattern_.count; ++s) {
    sampleX_[s] = fixedWrapped(pattern_.dx[s] / 16.0 + jitter.x);
    sampleY_[s] = fixedWrapped(pattern_.dy[s] / 16.0 + jitter.y);
    vp_.sampleMinX = std::min(vp_.sampleMinX, sampleX_[s]);
    vp_.sampleMaxX = std::max(vp_.sampleMaxX, sampleX_[s]);
    vp_.sampleMinY = std::min(vp_.sampleMinY, sampleY_[s]);
    vp_.sampleMaxY = std::max(vp_.sampleMaxY, sampleY_[s]);
  }
  shadeX_ = fixedWrapped(jitter.x);
  shadeY_ = fixedWrapped(jitter.y);
  vp_.jitter = Vec2(0.f);  // the geometry stays put; the samples move
}

void TileRasterizer::geometry(const GeometryInput& in, Vec2 jitter, bool perspectiveDepth, bool cullBackfaces,
                              Counters& counters) {
  setJitter(jitter);
  clipParams_.depthPlanesInW = in.nearW > 0.f && in.farW > in.nearW;
  clipParams_.nearW = in.nearW;
  clipParams_.farW = in.farW;
  // The w > epsilon plane must not cut in front of a near plane fitted to a millimetre-sized scene.
  clipParams_.wEpsilon = clipParams_.depthPlanesInW ? std::min(1e-6f, 0.5f * in.nearW) : 1e-6f;
  vp_.perspectiveDepth = perspectiveDepth;
  vp_.cullBackfaces = cullBackfaces;
  const std::size_t nChunks = (in.triangles + kChunkTriangles - 1) / kChunkTriangles;
  if (chunks_.size() < nChunks) {
    const std::size_t old = chunks_.size();
    chunks_.resize(nChunks);
    for (std::size_t c = old; c < nChunks; ++c) chunks_[c].bins.resize(tileCount());
  }
  activeChunks_ = nChunks;
  // Vertex pass: outcodes, and the projection of every vertex inside all planes.
  std::size_t nVerts = in.vertices;
  if (nVerts == 0)
    for (std::size_t k = 0; k < 3 * in.triangles; ++k) nVerts = std::max<std::size_t>(nVerts, in.indices[k] + 1);
  if (!in.verticesUnchanged || projectedVertices_ != nVerts) {
    if (screen_.size() < nVerts) screen_.resize(nVerts), code_.resize(nVerts);
    tbb::parallel_for(tbb::blocked_range<std::size_t>(0, nVerts, 8192), [&](const tbb::blocked_range<std::size_t>& r) {
      for (std::size_t v = r.begin(); v < r.end(); ++v) {
        const std::uint32_t c = outcode(in.clip[v], clipParams_);
        code_[v] = static_cast<std::uint8_t>(c);
        if (c == 0) screen_[v] = projectVertex(in.clip[v], vp_);
      }
    });
    projectedVertices_ = nVerts;
  }
  tbb::parallel_for(tbb::blocked_range<std::size_t>(0, nChunks, 1), [&](const tbb::blocked_range<std::size_t>& r) {
    for (std::size_t c = r.begin(); c < r.end(); ++c) {
      Chunk& ch = chunks_[c];
      ch.tris.clear();
      ch.clipBary.clear();
      for (auto& b : ch.bins) b.clear();
      Counters& cnt = ch.counters;
      cnt = Counters{};
      const std::size_t t0 = c * kChunkTriangles, t1 = std::min(in.triangles, t0 + kChunkTriangles);
      auto emit = [&](const auto& v, std::uint32_t prim, const Vec3* rows) {
        SetupTriangle st;
        const SetupResult res = setupTriangle(v, vp_, st);
        if (res != SetupResult::Emitted) {
          cnt.add(Counters::triangles_culled);
          return;
        }
        cnt.add(Counters::triangles_rasterized);
        st.prim = prim;
        st.clipRef = -1;
        if (rows) {
          st.clipRef = static_cast<std::int32_t>(ch.clipBary.size());
          ch.clipBary.push_back(rows[0]);
          ch.clipBary.push_back(st.swapped ? rows[2] : rows[1]);
          ch.clipBary.push_back(st.swapped ? rows[1] : rows[2]);
        }
        const std::uint32_t idx = static_cast<std::uint32_t>(ch.tris.size());
        ch.tris.push_back(st);
        const int tx0 = st.minX / kTileSize, tx1 = st.maxX / kTileSize;
        const int ty0 = st.minY / kTileSize, ty1 = st.maxY / kTileSize;
        for (int ty = ty0; ty <= ty1; ++ty)
          for (int tx = tx0; tx <= tx1; ++tx) ch.bins[std::size_t(ty) * tilesX_ + tx].push_back(idx);
      };
      for (std::size_t t = t0; t < t1; ++t) {
        if (in.group && in.group[t] == in.excludeGroup) continue;
        const std::uint32_t i0 = in.indices[3 * t], i1 = in.indices[3 * t + 1], i2 = in.indices[3 * t + 2];
        const std::uint32_t c0 = code_[i0], c1 = code_[i1], c2 = code_[i2];
        if (c0 & c1 & c2) {  // entirely outside one plane
          cnt.add(Counters::triangles_culled);
          continue;
        }
        if ((c0 | c1 | c2) == 0) {
          const ScreenVertex sv[3] = {screen_[i0], screen_[i1], screen_[i2]};
          emit(sv, static_cast<std::uint32_t>(t), nullptr);
          continue;
        }
        const Vec4 v[3] = {in.clip[i0], in.clip[i1], in.clip[i2]};
        // A non-finite clip vertex cannot be clipped. The Rasterizer never submits one (it drops and
        // counts degenerate primitives once per job at build); other callers' are culled here, per pass,
        // so they are not counted as degenerate_primitives again.
        if (!isFinite(Vec3(v[0])) || !isFinite(Vec3(v[1])) || !isFinite(Vec3(v[2])) || !std::isfinite(v[0].w) ||
            !std::isfinite(v[1].w) || !std::isfinite(v[2].w)) {
          cnt.add(Counters::triangles_culled);
          continue;
        }
        cnt.add(Counters::triangles_clipped);
        const ClipVertex cin[3] = {{v[0], Vec3(1, 0, 0)}, {v[1], Vec3(0, 1, 0)}, {v[2], Vec3(0, 0, 1)}};
        ClipVertex poly[kMaxClipVertices];
        const int n = clipPolygon(cin, c0 | c1 | c2, clipParams_, poly);
        // Fan triangulation of the convex polygon.
        for (int k = 1; k + 1 < n; ++k) {
          const Vec4 tv[3] = {poly[0].clip, poly[k].clip, poly[k + 1].clip};
          const Vec3 rows[3] = {poly[0].bary, poly[k].bary, poly[k + 1].bary};
          emit(tv, static_cast<std::uint32_t>(t), rows);
        }
      }
    }
  });
  for (std::size_t c = 0; c < nChunks; ++c) counters += chunks_[c].counters;
}

}  // namespace lucent::raster
