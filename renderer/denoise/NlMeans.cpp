#include "renderer/denoise/NlMeans.h"

#include <algorithm>
#include <cmath>
#include <cstring>
#include <limits>

#include "renderer/denoise/Simd.h"

namespace lucent::denoise {

namespace {
constexpr float kEpsilon = 1e-10f;
constexpr float kDistanceClamp = 1e4f;
constexpr int kTile = 64;

// d summed over the guide's channels for the pixels [x0, x0 + n) of row y and their partners at
// (x + dx, y + dy), into d (which it overwrites). The hot loop of every NL-means weight.
LUCENT_DENOISE_CLONES
void rowDistance(const Guide& g, int y, int x0, int n, int dx, int dy, float* __restrict d) {
  for (int x = 0; x < n; ++x) d[x] = 0.f;
  for (int c = 0; c < g.n; ++c) {
    const float* __restrict gp = g.g[c]->row(y) + x0;
    const float* __restrict gq = g.g[c]->row(y + dy) + x0 + dx;
    const float* __restrict vp = g.var[c]->row(y) + x0;
    const float* __restrict vq = g.var[c]->row(y + dy) + x0 + dx;
    const float sc = g.varScale[c];
    if (g.scale) {
      const float* __restrict sp = g.scale->row(y) + x0;
      const float* __restrict sq = g.scale->row(y + dy) + x0 + dx;
      for (int x = 0; x < n; ++x) {
        const float a = vp[x] * sc * sp[x], b = vq[x] * sc * sq[x];
        const float diff = gp[x] - gq[x];
        d[x] += (diff * diff - (a + std::min(a, b))) / (kEpsilon + (a + b));
      }
    } else {
      for (int x = 0; x < n; ++x) {
        const float a = vp[x] * sc, b = vq[x] * sc;
        const float diff = gp[x] - gq[x];
        d[x] += (diff * diff - (a + std::min(a, b))) / (kEpsilon + (a + b));
      }
    }
  }
  const float inv = 1.f / float(g.n);
  for (int x = 0; x < n; ++x) d[x] = std::min(d[x] * inv, kDistanceClamp);
}

// t[x] = sum of rows [a, b) of the pw-wide block d, for every x.
LUCENT_DENOISE_CLONES
void columnSums(const float* __restrict d, int pw, int a, int b, float* __restrict t) {
  for (int x = 0; x < pw; ++x) t[x] = 0.f;
  for (int k = a; k < b; ++k) {
    const float* __restrict row = d + std::size_t(k) * std::size_t(pw);
    for (int x = 0; x < pw; ++x) t[x] += row[x];
  }
}

// h[x] = scale * the mean of t over [x - F, x + F] clipped to [0, n): the patch means of a row.
LUCENT_DENOISE_CLONES
void boxRow(const float* __restrict t, int n, int F, float scale, float* __restrict h) {
  const int lo = std::min(F, n), hi = std::max(lo, n - F);  // [lo, hi): the whole window inside
  for (int x = lo; x < hi; ++x) h[x] = 0.f;
  for (int k = -F; k <= F; ++k)
    for (int x = lo; x < hi; ++x) h[x] += t[x + k];
  const float inner = scale / float(2 * F + 1);
  for (int x = lo; x < hi; ++x) h[x] *= inner;
  const auto edge = [&](int x) {
    const int a = std::max(0, x - F), b = std::min(n, x + F + 1);
    float acc = 0.f;
    for (int k = a; k < b; ++k) acc += t[k];
    h[x] = acc * scale / float(b - a);
  };
  for (int x = 0; x < lo; ++x) edge(x);
  for (int x = hi; x < n; ++x) edge(x);
}

LUCENT_DENOISE_CLONES
void weightsFromDistances(float* __restrict w, int n, float invK2) {
  for (int i = 0; i < n; ++i) {
    const float d = w[i] * invK2;
    w[i] = expNeg(d > 0.f ? -d : 0.f);
  }
}
}  // namespace

int nlmDistances(const Guide& guide, const Rect& rect, int dx, int dy, int F, int stride, float* out, NlmScratch& s,
                 std::size_t outStride) {
  const int W = guide.g[0]->w, H = guide.g[0]->h;
  const int gx0 = gridStart(rect.x0, stride), gy0 = gridStart(rect.y0, stride);
  const int gw = gridCount(rect.x0, rect.x1, stride), gh = gridCount(rect.y0, rect.y1, stride);
  for (std::size_t g = 0; g < std::size_t(gw) * std::size_t(gh); ++g) out[g * outStride] = std::numeric_limits<float>::infinity();
  // Pixels s with s and s + o both inside the image.
  const int vx0 = std::max(0, -dx), vx1 = std::min(W, W - dx), vy0 = std::max(0, -dy), vy1 = std::min(H, H - dy);
  const int px0 = std::max(rect.x0 - F, vx0), px1 = std::min(rect.x1 + F, vx1);
  const int py0 = std::max(rect.y0 - F, vy0), py1 = std::min(rect.y1 + F, vy1);
  if (px1 <= px0 || py1 <= py0 || gw == 0 || gh == 0) return gw;
  const int pw = px1 - px0, ph = py1 - py0;
  s.dist.resize(std::size_t(pw) * std::size_t(ph));
  for (int y = py0; y < py1; ++y) rowDistance(guide, y, px0, pw, dx, dy, &s.dist[std::size_t(y - py0) * std::size_t(pw)]);
  // Patch means: vertical sums over [y - F, y + F] (clipped to the padded range) for the grid rows,
  // whole rows at a time, then horizontal means at the grid columns. Grid pixels whose partner is
  // outside the image keep +infinity.
  s.tmp.resize(std::size_t(pw));
  s.box.resize(std::size_t(pw));
  for (int i = 0; i < gh; ++i) {
    const int y = gy0 + i * stride;
    if (y < vy0 || y >= vy1) continue;
    const int a = std::max(y - F, py0) - py0, b = std::min(y + F + 1, py1) - py0;
    columnSums(s.dist.data(), pw, a, b, s.tmp.data());
    boxRow(s.tmp.data(), pw, F, 1.f / float(b - a), s.box.data());
    if (stride == 1 && outStride == 1) {
      const int x0 = std::max(gx0, vx0), x1 = std::min(gx0 + gw, vx1);
      if (x1 > x0)
        std::memcpy(out + std::size_t(i) * std::size_t(gw) + std::size_t(x0 - gx0), &s.box[std::size_t(x0 - px0)],
                    std::size_t(x1 - x0) * sizeof(float));
      continue;
    }
    for (int j = 0; j < gw; ++j) {
      const int x = gx0 + j * stride;
      if (x < vx0 || x >= vx1) continue;
      out[(std::size_t(i) * std::size_t(gw) + std::size_t(j)) * outStride] = s.box[std::size_t(x - px0)];
    }
  }
  return gw;
}

void nlmWeights(const Guide& guide, const Rect& rect, int dx, int dy, int F, float k, float* out, NlmScratch& s) {
  nlmDistances(guide, rect, dx, dy, F, 1, out, s);
  weightsFromDistances(out, rect.width() * rect.height(), 1.f / (k * k));
}

namespace {
LUCENT_DENOISE_CLONES
void accumulateRow(float* __restrict acc, const float* __restrict w, const float* __restrict src, int n) {
  for (int x = 0; x < n; ++x) acc[x] += w[x] * src[x];
}
LUCENT_DENOISE_CLONES
void addRow(float* __restrict ws, const float* __restrict w, int n) {
  for (int x = 0; x < n; ++x) ws[x] += w[x];
}
}  // namespace

void nlmFilter(const Plane* const* in, Plane* const* out, int n, const Guide& guide, int F, int R, float k, int threads,
               std::vector<NlmScratch>& scratch) {
  const int W = guide.g[0]->w, H = guide.g[0]->h;
  for (int c = 0; c < n; ++c) out[c]->resize(W, H);
  scratch.resize(std::size_t(workers(threads)));
  forEachTile(W, H, kTile, threads, [&](int, const Rect& r, int worker) {
    NlmScratch& s = scratch[std::size_t(worker)];
    const std::size_t area = std::size_t(r.width()) * std::size_t(r.height());
    s.weights.resize(area);
    s.acc.assign(area * std::size_t(n + 1), 0.f);
    float* wsum = s.acc.data() + area * std::size_t(n);
    for (int dy = -R; dy <= R; ++dy)
      for (int dx = -R; dx <= R; ++dx) {
        nlmWeights(guide, r, dx, dy, F, k, s.weights.data(), s);
        const int x0 = std::max(r.x0, -dx), x1 = std::min(r.x1, W - dx);
        if (x1 <= x0) continue;
        for (int y = r.y0; y < r.y1; ++y) {
          if (y + dy < 0 || y + dy >= H) continue;
          const std::size_t row = std::size_t(y - r.y0) * std::size_t(r.width()) + std::size_t(x0 - r.x0);
          const float* wr = s.weights.data() + row;
          for (int c = 0; c < n; ++c)
            accumulateRow(s.acc.data() + area * std::size_t(c) + row, wr, in[c]->row(y + dy) + x0 + dx, x1 - x0);
          addRow(wsum + row, wr, x1 - x0);
        }
      }
    for (int y = r.y0; y < r.y1; ++y) {
      const std::size_t row = std::size_t(y - r.y0) * std::size_t(r.width());
      for (int c = 0; c < n; ++c) {
        float* o = out[c]->row(y);
        const float* acc = s.acc.data() + area * std::size_t(c) + row;
        for (int x = r.x0; x < r.x1; ++x) o[x] = acc[x - r.x0] / wsum[row + std::size_t(x - r.x0)];
      }
    }
  });
}

}  // namespace lucent::denoise
