#include "renderer/denoise/Nfor.h"

#include <cmath>
#include <limits>

#include "renderer/core/Error.h"

namespace lucent::denoise {

namespace {
// The feature groups that share prefilter weights: albedo, normal, depth.
constexpr int kGroups[3][2] = {{0, 3}, {3, 6}, {6, 7}};
}  // namespace

std::size_t Nfor::bytes() const {
  std::size_t b = invNa_.bytes() + invNb_.bytes() + wsum_[0].bytes() + wsum_[1].bytes();
  for (int k = 0; k < kFeatureChannels; ++k) b += faP_[k].bytes() + fbP_[k].bytes();
  for (int i = 0; i < 2; ++i)
    for (int c = 0; c < 3; ++c) b += fA_[i][c].bytes() + fB_[i][c].bytes();
  for (int i = 0; i < 3; ++i) b += mse_[i].bytes() + mseF_[i].bytes() + sel_[i].bytes() + varM_[i].bytes() + tmp_[i].bytes();
  for (const RegressionScratch& s : reg_) b += (s.dist.capacity() + s.rows.capacity()) * sizeof(float);
  return b;
}

double Nfor::run(const DenoiseInput& in, Image& out, const Rect* region) {
  if (!in.halves) throw Error("nfor: the film has no halves to denoise with (fewer than two samples a pixel)");
  const int W = in.width, H = in.height;
  const std::size_t n = std::size_t(W) * std::size_t(H);
  const int threads = o_.threads;

  // 1. Features, cross-prefiltered: A's with weights from B and B's with weights from A.
  const int nf = in.features ? kFeatureChannels : 0;
  float ridge[kFeatureChannels] = {};
  if (nf) {
    invNa_.resize(W, H), invNb_.resize(W, H);
    for (std::size_t i = 0; i < n; ++i) {
      invNa_.v[i] = in.na.v[i] > 0.f ? 1.f / in.na.v[i] : 0.f;
      invNb_.v[i] = in.nb.v[i] > 0.f ? 1.f / in.nb.v[i] : 0.f;
    }
    for (const auto& g : kGroups) {
      Guide fromB, fromA;
      fromB.scale = &invNb_, fromA.scale = &invNa_;
      const Plane* srcA[3];
      const Plane* srcB[3];
      Plane* dstA[3];
      Plane* dstB[3];
      for (int k = g[0]; k < g[1]; ++k) {
        fromB.add(in.fb[k], in.fvar[k]);
        fromA.add(in.fa[k], in.fvar[k]);
        srcA[k - g[0]] = &in.fa[k], srcB[k - g[0]] = &in.fb[k];
        dstA[k - g[0]] = &faP_[k], dstB[k - g[0]] = &fbP_[k];
      }
      nlmFilter(srcA, dstA, g[1] - g[0], fromB, o_.prefilterPatch, o_.prefilterRadius, o_.prefilterK, threads, nlm_);
      nlmFilter(srcB, dstB, g[1] - g[0], fromA, o_.prefilterPatch, o_.prefilterRadius, o_.prefilterK, threads, nlm_);
    }
    for (int k = 0; k < kFeatureChannels; ++k) {
      double s = 0, s2 = 0;
      for (std::size_t i = 0; i < n; ++i) {
        const double v = 0.5 * (double(faP_[k].v[i]) + double(fbP_[k].v[i]));
        s += v, s2 += v * v;
      }
      ridge[k] = float(std::max(0.0, s2 / double(n) - (s / double(n)) * (s / double(n))));
    }
  }

  // 2. Two strengths, each half regressed with the other half's weights and features.
  Guide guideA, guideB;
  for (int c = 0; c < 3; ++c) {
    guideA.add(in.a[c], in.dvar[c], float(in.kA));
    guideB.add(in.b[c], in.dvar[c], float(in.kB));
  }
  const Plane* ya[3] = {&in.a[0], &in.a[1], &in.a[2]};
  const Plane* yb[3] = {&in.b[0], &in.b[1], &in.b[2]};
  const Plane* featA[kFeatureChannels];
  const Plane* featB[kFeatureChannels];
  for (int k = 0; k < nf; ++k) featA[k] = &faP_[k], featB[k] = &fbP_[k];
  {
    RegressionParams p = o_.regression;
    p.strengths = 2;
    p.k[0] = o_.strengths[0], p.k[1] = o_.strengths[1];
    Plane* const oa[2][3] = {{&fA_[0][0], &fA_[0][1], &fA_[0][2]}, {&fA_[1][0], &fA_[1][1], &fA_[1][2]}};
    Plane* const ob[2][3] = {{&fB_[0][0], &fB_[0][1], &fB_[0][2]}, {&fB_[1][0], &fB_[1][1], &fB_[1][2]}};
    collaborativeRegression(ya, guideB, featB, nf, ridge, p, threads, oa, wsum_, reg_);
    collaborativeRegression(yb, guideA, featA, nf, ridge, p, threads, ob, wsum_, reg_);
  }

  // 3. Per-pixel MSE of each candidate (summed over channels): for f_A, (f_A - B)^2 estimates
  // MSE(f_A) + var(B); the blend alpha f_A + beta f_B loses alpha beta (f_A - f_B)^2 of the mean of the
  // two. The raw pixel's MSE is var(mean).
  for (int i = 0; i < 3; ++i) mse_[i].resize(W, H), varM_[i].resize(W, H), tmp_[i].resize(W, H);
  for (std::size_t i = 0; i < n; ++i) {
    const float al = in.alpha(i), be = 1.f - al;
    float m[3] = {0.f, 0.f, 0.f};
    for (int c = 0; c < 3; ++c) {
      const float A = in.a[c].v[i], B = in.b[c].v[i], vA = in.varA(c, i), vB = in.varB(c, i);
      for (int s = 0; s < 2; ++s) {
        const float fa = fA_[s][c].v[i], fb = fB_[s][c].v[i];
        m[s] += al * ((fa - B) * (fa - B) - vB) + be * ((fb - A) * (fb - A) - vA) - al * be * (fa - fb) * (fa - fb);
      }
      varM_[c].v[i] = in.varMean(c, i);
      m[2] += varM_[c].v[i];
    }
    for (int s = 0; s < 3; ++s) mse_[s].v[i] = m[s];
  }

  // 4. The MSE maps smoothed with weights from the image, the candidate of least MSE per pixel, and
  // that choice smoothed the same way into blend weights.
  Guide guideM;
  for (int c = 0; c < 3; ++c) guideM.add(in.mean[c], varM_[c]);
  {
    const Plane* src[3] = {&mse_[0], &mse_[1], &mse_[2]};
    Plane* dst[3] = {&mseF_[0], &mseF_[1], &mseF_[2]};
    nlmFilter(src, dst, 3, guideM, o_.msePatch, o_.mseRadius, o_.mseK, threads, nlm_);
  }
  for (std::size_t i = 0; i < n; ++i) {
    int best = 2;  // ties go to the raw pixel
    for (int s = 0; s < 2; ++s)
      if (mseF_[s].v[i] < mseF_[best].v[i]) best = s;
    for (int s = 0; s < 3; ++s) tmp_[s].v[i] = s == best ? 1.f : 0.f;
  }
  {
    const Plane* src[3] = {&tmp_[0], &tmp_[1], &tmp_[2]};
    Plane* dst[3] = {&sel_[0], &sel_[1], &sel_[2]};
    nlmFilter(src, dst, 3, guideM, o_.msePatch, o_.mseRadius, o_.mseK, threads, nlm_);
  }

  // 5. The blend of each half, the image, and its error estimate (the denoised halves' disagreement,
  // DenoiseInput::relativeMse).
  out.width = W, out.height = H;
  out.rgb.resize(3 * n);
  double rel = 0.0;
  std::size_t counted = 0;
  for (std::size_t i = 0; i < n; ++i) {
    const float al = in.alpha(i), be = 1.f - al;
    const float s0 = sel_[0].v[i], s1 = sel_[1].v[i], s2 = sel_[2].v[i];
    const int px = int(i % std::size_t(W)), py = int(i / std::size_t(W));
    const bool inRegion = !region || (px >= region->x0 && px < region->x1 && py >= region->y0 && py < region->y1);
    counted += inRegion;
    for (int c = 0; c < 3; ++c) {
      // Blended in irradiance, then multiplied back by each half's albedo (the raw share gives back the
      // raw halves exactly).
      const float A = in.a[c].v[i], B = in.b[c].v[i];
      const float oA = (s0 * fA_[0][c].v[i] + s1 * fA_[1][c].v[i] + s2 * A) * in.modA[c].v[i];
      const float oB = (s0 * fB_[0][c].v[i] + s1 * fB_[1][c].v[i] + s2 * B) * in.modB[c].v[i];
      out.rgb[3 * i + std::size_t(c)] = al * oA + be * oB;
      if (inRegion) rel += in.relativeMse(i, oA, oB);
    }
  }
  return std::sqrt(std::max(0.0, rel / double(3 * std::max<std::size_t>(counted, 1))));
}

}  // namespace lucent::denoise
