#include "renderer/denoise/Regression.h"

#include <algorithm>
#include <cmath>
#include <cstring>
#include <limits>

#include "renderer/denoise/Simd.h"

namespace lucent::denoise {

namespace {

using V8 = float __attribute__((vector_size(32)));
constexpr int kMaxFeatures = 7;
constexpr int kMaxD = 3 + kMaxFeatures;  // constant, screen x, screen y, features
constexpr int kRow = 16;                 // a row of the normal equations: the regressors, the 3 channels
// Every pixel also keeps its own value at this weight, so that one no window predicts (a thin feature
// between fit centres) stays itself instead of dividing by zero.
constexpr float kSelfWeight = 1e-4f;

// Solves (M + ridge) beta = rhs for 3 right-hand sides by Cholesky in double. M is d x d, symmetric
// positive semi-definite (a weighted Gram matrix, upper rows of acc): the ridge makes it definite.
void solve(int d, const float (*acc)[kRow], const double* ridgeAbs, float (*beta)[3]) {
  double L[kMaxD][kMaxD];
  double b[kMaxD][3];
  for (int i = 0; i < d; ++i) {
    for (int j = 0; j <= i; ++j) L[i][j] = double(acc[j][i]);
    L[i][i] += 1e-4 * double(acc[i][i]) + ridgeAbs[i];
    for (int c = 0; c < 3; ++c) b[i][c] = double(acc[i][kMaxD + c]);
  }
  for (int i = 0; i < d; ++i) {
    for (int j = 0; j <= i; ++j) {
      double s = L[i][j];
      for (int m = 0; m < j; ++m) s -= L[i][m] * L[j][m];
      if (i == j) L[i][i] = std::sqrt(std::max(s, 1e-30));
      else L[i][j] = s / L[j][j];
    }
  }
  double z[kMaxD][3], x[kMaxD][3];
  for (int c = 0; c < 3; ++c) {
    for (int i = 0; i < d; ++i) {
      double s = b[i][c];
      for (int m = 0; m < i; ++m) s -= L[i][m] * z[m][c];
      z[i][c] = s / L[i][i];
    }
    for (int i = d - 1; i >= 0; --i) {
      double s = z[i][c];
      for (int m = i + 1; m < d; ++m) s -= L[m][i] * x[m][c];
      x[i][c] = s / L[i][i];
    }
  }
  for (int i = 0; i < d; ++i)
    for (int c = 0; c < 3; ++c) beta[i][c] = float(x[i][c]);
}

struct TileJob {
  const Plane* const* y;
  const Plane* const* features;
  int nf, d, W, R, side, nOff, stride, strengths;
  float invK2[2];
  const float* ridge;
  Plane* const (*out)[3];
  Plane* wsum;
};

// Σ_o a[o] b[o] over n (a multiple of 8) floats, four such sums at once (a against b0..b3).
inline void dot4(const float* __restrict a, const float* __restrict b0, const float* __restrict b1,
                 const float* __restrict b2, const float* __restrict b3, int n, float* out) {
  V8 s0{}, s1{}, s2{}, s3{};
  for (int o = 0; o < n; o += 8) {
    V8 va, v0, v1, v2, v3;
    std::memcpy(&va, a + o, sizeof va);
    std::memcpy(&v0, b0 + o, sizeof va);
    std::memcpy(&v1, b1 + o, sizeof va);
    std::memcpy(&v2, b2 + o, sizeof va);
    std::memcpy(&v3, b3 + o, sizeof va);
    s0 += va * v0, s1 += va * v1, s2 += va * v2, s3 += va * v3;
  }
  const V8 t[4] = {s0, s1, s2, s3};
  for (int k = 0; k < 4; ++k) {
    float sum = 0.f;
    for (int l = 0; l < 8; ++l) sum += t[k][l];
    out[k] = sum;
  }
}

// Every fit of one tile. Per centre, everything runs across the window's offsets, which are laid out
// row by row (o = (dy + R) side + dx + R, padded to a multiple of 8): the regressors and the image as
// one array per quantity (read contiguously from the planes, a row of the window at a time), the
// weights of both strengths from the distances (s.dist, centre-major), the Gram matrices and right-hand
// sides as dot products over the window, the solutions, and the predictions, added back a row at a
// time. Offsets outside the image weigh 0.
LUCENT_DENOISE_CLONES
void fitTile(const TileJob& job, const Rect& r, RegressionScratch& s) {
  const int stride = job.stride, R = job.R, side = job.side, d = job.d, W = job.W, nOff = job.nOff;
  const int H = job.out[0][0]->h;
  const int nPad = (nOff + 7) / 8 * 8;
  const int gx0 = gridStart(r.x0, stride), gy0 = gridStart(r.y0, stride);
  const int gw = gridCount(r.x0, r.x1, stride), gh = gridCount(r.y0, r.y1, stride);
  const float invR = 1.f / float(std::max(R, 1));
  // Arrays of nPad floats: X[0..kMaxD), Y[0..3), Wt[0..2), WX (scratch), P[2][3].
  float* base = s.rows.data();
  float* X[kMaxD];
  for (int i = 0; i < kMaxD; ++i) X[i] = base + std::size_t(i) * std::size_t(nPad);
  float* Y[3] = {base + std::size_t(kMaxD) * nPad, base + std::size_t(kMaxD + 1) * nPad, base + std::size_t(kMaxD + 2) * nPad};
  float* Wt[2] = {base + std::size_t(kMaxD + 3) * nPad, base + std::size_t(kMaxD + 4) * nPad};
  float* WX = base + std::size_t(kMaxD + 5) * nPad;
  float* P[2][3];
  for (int st = 0; st < 2; ++st)
    for (int c = 0; c < 3; ++c) P[st][c] = base + std::size_t(kMaxD + 6 + 3 * st + c) * std::size_t(nPad);
  // The screen-position regressors and the constant do not depend on the centre.
  for (int o = 0; o < nPad; ++o) {
    X[0][o] = 1.f;
    X[1][o] = o < nOff ? float(o % side - R) * invR : 0.f;
    X[2][o] = o < nOff ? float(o / side - R) * invR : 0.f;
  }
  double ridgeAbs[kMaxD] = {};
  for (int gi = 0; gi < gh; ++gi)
    for (int gj = 0; gj < gw; ++gj) {
      const int cx = gx0 + gj * stride, cy = gy0 + gi * stride;
      const std::size_t ci = std::size_t(gi) * std::size_t(gw) + std::size_t(gj);
      const std::size_t cg = std::size_t(cy) * std::size_t(W) + std::size_t(cx);
      const float* __restrict D = s.dist.data() + ci * std::size_t(nOff);
      for (int o = 0; o < nOff; ++o) {
        const float Dp = D[o] > 0.f ? D[o] : 0.f;
        Wt[0][o] = expNeg(-Dp * job.invK2[0]);
        Wt[1][o] = expNeg(-Dp * job.invK2[1]);
      }
      for (int o = nOff; o < nPad; ++o) Wt[0][o] = Wt[1][o] = 0.f;
      // The window's rows: features relative to the centre's, and the image; zero outside the image.
      const int kx0 = std::max(0, R - cx), kx1 = std::min(side, W - cx + R);
      for (int row = 0; row < side; ++row) {
        const int y = cy + row - R;
        const std::size_t o0 = std::size_t(row) * std::size_t(side);
        const bool inside = y >= 0 && y < H;
        for (int f = 0; f < kMaxD - 3; ++f) {
          float* __restrict xr = X[3 + f] + o0;
          if (!inside || f >= job.nf) {
            for (int k = 0; k < side; ++k) xr[k] = 0.f;
            continue;
          }
          const float* __restrict src = job.features[f]->row(y);
          const float fc = job.features[f]->v[cg];
          for (int k = 0; k < kx0; ++k) xr[k] = 0.f;
          for (int k = kx0; k < kx1; ++k) xr[k] = src[cx - R + k] - fc;
          for (int k = kx1; k < side; ++k) xr[k] = 0.f;
        }
        for (int c = 0; c < 3; ++c) {
          float* __restrict yr = Y[c] + o0;
          if (!inside) {
            for (int k = 0; k < side; ++k) yr[k] = 0.f;
            continue;
          }
          const float* __restrict src = job.y[c]->row(y);
          for (int k = 0; k < kx0; ++k) yr[k] = 0.f;
          for (int k = kx0; k < kx1; ++k) yr[k] = src[cx - R + k];
          for (int k = kx1; k < side; ++k) yr[k] = 0.f;
        }
      }
      for (int i = 3; i < kMaxD; ++i)
        for (int o = nOff; o < nPad; ++o) X[i][o] = 0.f;
      for (int c = 0; c < 3; ++c)
        for (int o = nOff; o < nPad; ++o) Y[c][o] = 0.f;

      for (int st = 0; st < job.strengths; ++st) {
        // The Gram matrix (upper triangle, acc[i][j] for j >= i) and the right-hand sides.
        alignas(64) float acc[kMaxD][kRow] = {};
        for (int i = 0; i < d; ++i) {
          for (int o = 0; o < nPad; ++o) WX[o] = Wt[st][o] * X[i][o];
          // Row i of the Gram matrix from the diagonal on, and the three right-hand sides, four dot
          // products at a time (a short last group repeats its last target).
          const float* tgt[kMaxD + 3];
          float* dst[kMaxD + 3];
          int nt = 0;
          for (int j = i; j < d; ++j) tgt[nt] = X[j], dst[nt++] = &acc[i][j];
          for (int c = 0; c < 3; ++c) tgt[nt] = Y[c], dst[nt++] = &acc[i][kMaxD + c];
          for (int k = 0; k < nt; k += 4) {
            float tmp[4];
            dot4(WX, tgt[k], tgt[std::min(k + 1, nt - 1)], tgt[std::min(k + 2, nt - 1)], tgt[std::min(k + 3, nt - 1)],
                 nPad, tmp);
            for (int l = 0; l < 4 && k + l < nt; ++l) *dst[k + l] = tmp[l];
          }
        }
        const double total = double(acc[0][0]);
        if (!(total > 0.0)) continue;
        // Degenerate features (constant over the window, or copies of each other) get a small absolute
        // ridge on the scale of the feature's variance over the image.
        ridgeAbs[0] = 0.0;
        ridgeAbs[1] = ridgeAbs[2] = 1e-6 * total;
        for (int f = 0; f < d - 3; ++f) ridgeAbs[3 + f] = 1e-6 * double(job.ridge[f]) * total;
        float beta[kMaxD][3] = {};
        solve(d, acc, ridgeAbs, beta);
        // Predictions across the window, eight offsets at a time.
        for (int o = 0; o < nPad; o += 8) {
          V8 p0 = V8{} + beta[0][0], p1 = V8{} + beta[0][1], p2 = V8{} + beta[0][2];
          for (int i = 1; i < d; ++i) {
            V8 x;
            std::memcpy(&x, X[i] + o, sizeof x);
            p0 += beta[i][0] * x, p1 += beta[i][1] * x, p2 += beta[i][2] * x;
          }
          std::memcpy(P[st][0] + o, &p0, sizeof p0);
          std::memcpy(P[st][1] + o, &p1, sizeof p1);
          std::memcpy(P[st][2] + o, &p2, sizeof p2);
        }
        // Added back, a row of the window at a time.
        Plane* const* out = job.out[st];
        Plane& ws = job.wsum[st];
        for (int row = 0; row < side; ++row) {
          const int y = cy + row - R;
          if (y < 0 || y >= H) continue;
          const std::size_t o0 = std::size_t(row) * std::size_t(side);
          const float* __restrict w = Wt[st] + o0;
          const float* __restrict q0 = P[st][0] + o0;
          const float* __restrict q1 = P[st][1] + o0;
          const float* __restrict q2 = P[st][2] + o0;
          float* __restrict d0 = out[0]->row(y);
          float* __restrict d1 = out[1]->row(y);
          float* __restrict d2 = out[2]->row(y);
          float* __restrict dw = ws.row(y);
          const int x0 = cx - R;
          for (int k = kx0; k < kx1; ++k) {
            d0[x0 + k] += w[k] * q0[k];
            d1[x0 + k] += w[k] * q1[k];
            d2[x0 + k] += w[k] * q2[k];
            dw[x0 + k] += w[k];
          }
        }
      }
    }
}

}  // namespace

void collaborativeRegression(const Plane* const* y, const Guide& guide, const Plane* const* features, int nf,
                             const float* ridge, const RegressionParams& p, int threads, Plane* const (*out)[3],
                             Plane* wsum, std::vector<RegressionScratch>& scratch) {
  const int W = guide.g[0]->w, H = guide.g[0]->h;
  const int R = p.R, side = 2 * R + 1, nOff = side * side;
  const int strengths = std::clamp(p.strengths, 1, 2);
  for (int st = 0; st < strengths; ++st) {
    for (int c = 0; c < 3; ++c) {
      out[st][c]->resize(W, H);
      out[st][c]->fill(0.f);
    }
    wsum[st].resize(W, H);
    wsum[st].fill(0.f);
  }
  TileJob job{y, features, std::min(nf, kMaxFeatures), 3 + std::min(nf, kMaxFeatures), W, R, side, nOff,
              std::max(1, p.stride), strengths, {1.f / (p.k[0] * p.k[0]), 1.f / (p.k[1] * p.k[1])}, ridge, out, wsum};
  scratch.resize(std::size_t(workers(threads)));
  // Tiles at least 2R wide: the tiles of one phase of the 2 x 2 pattern then never write the same pixel
  // (a fit writes up to R beyond its tile), so the four phases need no locks and the sums do not depend
  // on the order the tiles run in.
  const int tile = std::max(64, 2 * R);
  for (int phase = 0; phase < 4; ++phase) {
    forEachTile(
        W, H, tile, threads,
        [&](int, const Rect& r, int worker) {
          RegressionScratch& s = scratch[std::size_t(worker)];
          const std::size_t nc = std::size_t(gridCount(r.x0, r.x1, job.stride)) * std::size_t(gridCount(r.y0, r.y1, job.stride));
          s.dist.resize(nc * std::size_t(nOff));
          for (int o = 0; o < nOff; ++o)
            nlmDistances(guide, r, o % side - R, o / side - R, p.F, job.stride, s.dist.data() + o, s.nlm, std::size_t(nOff));
          s.rows.resize(std::size_t((nOff + 7) / 8 * 8) * std::size_t(kMaxD + 12));
          fitTile(job, r, s);
        },
        [&](int bx, int by) { return (bx & 1) == (phase & 1) && (by & 1) == (phase >> 1); });
  }
  for (int st = 0; st < strengths; ++st)
    for (std::size_t i = 0; i < wsum[st].v.size(); ++i) {
      const float inv = 1.f / (wsum[st].v[i] + kSelfWeight);
      for (int c = 0; c < 3; ++c) out[st][c]->v[i] = (out[st][c]->v[i] + kSelfWeight * y[c]->v[i]) * inv;
    }
}

}  // namespace lucent::denoise
