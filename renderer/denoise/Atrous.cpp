#include "renderer/denoise/Atrous.h"

#include <cmath>
#include <limits>

#include "renderer/denoise/Simd.h"

namespace lucent::denoise {

namespace {
constexpr float kB3[5] = {1.f / 16.f, 1.f / 4.f, 3.f / 8.f, 1.f / 4.f, 1.f / 16.f};
constexpr int kTile = 64;
constexpr float kLum[3] = {0.2126f, 0.7152f, 0.0722f};
}  // namespace

namespace {
// One tap (offset) of one pass over a row of pixels p, their partners q: the edge-stopping weight and
// the weighted sums. Pointers are at p's and q's first pixel.
struct TapRow {
  const float *lp, *lq, *sinv;                 // luminance of p and q, 1 / (sigma_l sqrt(var)) at p
  const float *np[3], *nq[3], *fp, *fq;        // unit normals; fp, fq 1 where a pixel has none
  const float *zp, *zq, *zg, *ze;              // depth of p and q; at p the depth scale: dist zg + ze
  const float* src[7];                         // the halves' channels and the variance, at q
  float* acc[7];
  float* wsum;
};

LUCENT_DENOISE_CLONES
void tapRow(const TapRow& t, int n, float h, float dist, bool features) {
  float* __restrict ws = t.wsum;
  if (features) {
    for (int x = 0; x < n; ++x) {
      float e = std::fabs(t.lp[x] - t.lq[x]) * t.sinv[x];
      e += std::fabs(t.zp[x] - t.zq[x]) / (dist * t.zg[x] + t.ze[x]);
      float nd = t.np[0][x] * t.nq[0][x] + t.np[1][x] * t.nq[1][x] + t.np[2][x] * t.nq[2][x];
      nd = nd > 0.f ? nd : 0.f;
      nd *= nd, nd *= nd, nd *= nd, nd *= nd, nd *= nd, nd *= nd, nd *= nd;  // ^128
      // Pixels without a normal (the path escaped) agree with each other only.
      nd = t.fp[x] * t.fq[x] > 0.f ? 1.f : nd;
      const float w = h * nd * expNeg(-e);
      for (int c = 0; c < 6; ++c) t.acc[c][x] += w * t.src[c][x];
      t.acc[6][x] += w * w * t.src[6][x];
      ws[x] += w;
    }
  } else {
    for (int x = 0; x < n; ++x) {
      const float w = h * expNeg(-std::fabs(t.lp[x] - t.lq[x]) * t.sinv[x]);
      for (int c = 0; c < 6; ++c) t.acc[c][x] += w * t.src[c][x];
      t.acc[6][x] += w * w * t.src[6][x];
      ws[x] += w;
    }
  }
}

// out = [1 2 1] / 4 [1 2 1]^T / 4 of in, the weights of taps outside the plane left out.
void gauss3(const Plane& in, Plane& out, Plane& tmp) {
  const int W = in.w, H = in.h;
  tmp.resize(W, H), out.resize(W, H);
  for (int y = 0; y < H; ++y) {
    const float* s = in.row(y);
    float* d = tmp.row(y);
    for (int x = 0; x < W; ++x) {
      float acc = 0.5f * s[x], w = 0.5f;
      if (x > 0) acc += 0.25f * s[x - 1], w += 0.25f;
      if (x + 1 < W) acc += 0.25f * s[x + 1], w += 0.25f;
      d[x] = acc / w;
    }
  }
  for (int y = 0; y < H; ++y) {
    const float* c = tmp.row(y);
    const float* u = y > 0 ? tmp.row(y - 1) : nullptr;
    const float* l = y + 1 < H ? tmp.row(y + 1) : nullptr;
    const float w = 0.5f + (u ? 0.25f : 0.f) + (l ? 0.25f : 0.f);
    float* d = out.row(y);
    for (int x = 0; x < W; ++x) d[x] = (0.5f * c[x] + (u ? 0.25f * u[x] : 0.f) + (l ? 0.25f * l[x] : 0.f)) / w;
  }
}
}  // namespace

std::size_t Atrous::bytes() const {
  std::size_t b = 0;
  for (const Plane* p : {&depth_, &depthScale_, &depthFloor_, &noNormal_, &lum_, &sigmaInv_, &tmp_, &alpha_}) b += p->bytes();
  for (const Plane& p : cur_) b += p.bytes();
  for (const Plane& p : next_) b += p.bytes();
  for (int c = 0; c < 3; ++c) b += normal_[c].bytes();
  return b;
}

double Atrous::run(const DenoiseInput& in, Image& out, const Rect* region) {
  const int W = in.width, H = in.height;
  const std::size_t n = std::size_t(W) * std::size_t(H);
  for (Plane& p : cur_) p.resize(W, H);
  for (Plane& p : next_) p.resize(W, H);
  for (int c = 0; c < 3; ++c) normal_[c].resize(W, H);
  for (Plane* p : {&depth_, &depthScale_, &depthFloor_, &noNormal_, &lum_, &sigmaInv_, &tmp_, &alpha_}) p->resize(W, H);
  const bool features = in.features;
  scratch_.resize(std::size_t(workers(o_.threads)));

  // Level 0: the demodulated halves and the luminance variance of the demodulated mean; the guides
  // (the features' whole-pixel means).
  for (std::size_t i = 0; i < n; ++i) {
    const float al = in.alpha(i), be = 1.f - al;
    alpha_.v[i] = al;
    float varL = 0.f;
    for (int c = 0; c < 3; ++c) {
      cur_[c].v[i] = in.a[c].v[i];  // already demodulated (DenoiseInput)
      cur_[3 + c].v[i] = in.b[c].v[i];
      varL += kLum[c] * kLum[c] * in.varMean(c, i);
      normal_[c].v[i] = features ? al * in.fa[3 + c].v[i] + be * in.fb[3 + c].v[i] : 0.f;
    }
    cur_[6].v[i] = varL;
    // Unit normals: a pixel's mean normal is shorter where its samples disagree (edges), and (n.n)^128
    // would then reject the pixel itself.
    const float len = std::sqrt(normal_[0].v[i] * normal_[0].v[i] + normal_[1].v[i] * normal_[1].v[i] +
                                normal_[2].v[i] * normal_[2].v[i]);
    noNormal_.v[i] = len > 1e-6f ? 0.f : 1.f;
    if (len > 1e-6f)
      for (int c = 0; c < 3; ++c) normal_[c].v[i] /= len;
    depth_.v[i] = features ? al * in.fa[6].v[i] + be * in.fb[6].v[i] : 0.f;
  }
  // The depth difference a tap may have: sigma_z times the depth change per pixel (the larger central
  // difference) times the tap's distance, plus a relative floor. A slanted plane keeps its own taps, a
  // silhouette does not.
  for (int y = 0; y < H; ++y)
    for (int x = 0; x < W; ++x) {
      const float gx = 0.5f * std::fabs(depth_.at(std::min(x + 1, W - 1), y) - depth_.at(std::max(x - 1, 0), y));
      const float gy = 0.5f * std::fabs(depth_.at(x, std::min(y + 1, H - 1)) - depth_.at(x, std::max(y - 1, 0)));
      depthScale_.at(x, y) = o_.sigmaDepth * std::max(gx, gy);
      depthFloor_.at(x, y) = 1e-3f * depth_.at(x, y) + 1e-8f;
    }

  for (int it = 0; it < o_.iterations; ++it) {
    const int step = 1 << it;
    // The luminance of the current mean, and 1 / (sigma_l sqrt(variance)), the variance first smoothed
    // by a 3x3 Gaussian (SVGF).
    for (std::size_t i = 0; i < n; ++i) {
      const float al = alpha_.v[i], be = 1.f - al;
      lum_.v[i] = kLum[0] * (al * cur_[0].v[i] + be * cur_[3].v[i]) + kLum[1] * (al * cur_[1].v[i] + be * cur_[4].v[i]) +
                  kLum[2] * (al * cur_[2].v[i] + be * cur_[5].v[i]);
    }
    gauss3(cur_[6], sigmaInv_, tmp_);
    for (float& v : sigmaInv_.v) v = 1.f / (o_.sigmaLuminance * std::sqrt(std::max(v, 0.f)) + 1e-6f);
    forEachTile(W, H, kTile, o_.threads, [&](int, const Rect& r, int worker) {
      const int rw = r.width();
      std::vector<float>& acc = scratch_[std::size_t(worker)];
      acc.resize(std::size_t(rw) * 8);
      for (int y = r.y0; y < r.y1; ++y) {
        std::fill(acc.begin(), acc.end(), 0.f);
        for (int tj = 0; tj < 5; ++tj) {
          const int yq = y + (tj - 2) * step;
          if (yq < 0 || yq >= H) continue;
          for (int ti = 0; ti < 5; ++ti) {
            const int ox = (ti - 2) * step;
            const int x0 = std::max(r.x0, -ox), x1 = std::min(r.x1, W - ox);
            if (x1 <= x0) continue;
            const std::size_t p = std::size_t(y) * std::size_t(W) + std::size_t(x0);
            const std::size_t q = std::size_t(yq) * std::size_t(W) + std::size_t(x0 + ox);
            TapRow t;
            t.lp = &lum_.v[p], t.lq = &lum_.v[q], t.sinv = &sigmaInv_.v[p];
            for (int c = 0; c < 3; ++c) t.np[c] = &normal_[c].v[p], t.nq[c] = &normal_[c].v[q];
            t.fp = &noNormal_.v[p], t.fq = &noNormal_.v[q];
            t.zp = &depth_.v[p], t.zq = &depth_.v[q], t.zg = &depthScale_.v[p], t.ze = &depthFloor_.v[p];
            for (int c = 0; c < 7; ++c) {
              t.src[c] = &cur_[c].v[q];
              t.acc[c] = &acc[std::size_t(c) * std::size_t(rw) + std::size_t(x0 - r.x0)];
            }
            t.wsum = &acc[7 * std::size_t(rw) + std::size_t(x0 - r.x0)];
            const float dist = float(step) * std::sqrt(float((ti - 2) * (ti - 2) + (tj - 2) * (tj - 2)));
            tapRow(t, x1 - x0, kB3[ti] * kB3[tj], dist, features);
          }
        }
        for (int x = r.x0; x < r.x1; ++x) {
          const std::size_t p = std::size_t(y) * std::size_t(W) + std::size_t(x);
          const std::size_t a = std::size_t(x - r.x0);
          const float inv = 1.f / acc[7 * std::size_t(rw) + a];
          for (int c = 0; c < 6; ++c) next_[c].v[p] = acc[std::size_t(c) * std::size_t(rw) + a] * inv;
          next_[6].v[p] = acc[6 * std::size_t(rw) + a] * inv * inv;
        }
      }
    });
    for (int c = 0; c < 7; ++c) std::swap(cur_[c], next_[c]);
  }

  // Remodulate, and estimate the error as NFOR does (DenoiseInput::relativeMse).
  out.width = W, out.height = H;
  out.rgb.resize(3 * n);
  double rel = 0.0;
  std::size_t counted = 0;
  for (std::size_t i = 0; i < n; ++i) {
    const float al = alpha_.v[i], be = 1.f - al;
    const int px = int(i % std::size_t(W)), py = int(i / std::size_t(W));
    const bool inRegion = !region || (px >= region->x0 && px < region->x1 && py >= region->y0 && py < region->y1);
    counted += inRegion;
    for (int c = 0; c < 3; ++c) {
      const float oA = cur_[c].v[i] * in.modA[c].v[i], oB = cur_[3 + c].v[i] * in.modB[c].v[i];
      out.rgb[3 * i + std::size_t(c)] = al * oA + be * oB;
      if (in.halves && inRegion) rel += in.relativeMse(i, oA, oB);
    }
  }
  if (!in.halves) return std::numeric_limits<double>::infinity();
  return std::sqrt(std::max(0.0, rel / double(3 * std::max<std::size_t>(counted, 1))));
}

}  // namespace lucent::denoise
