#include "renderer/denoise/DenoiseInput.h"

#include <cmath>

namespace lucent::denoise {

namespace {
constexpr int kCalibrationRadius = 3;  // the 7x7 window of the i.i.d.-to-halves ratio
constexpr int kSpatialRadius = 2;      // the 5x5 window of the spatial variance (no halves)
}  // namespace

std::size_t DenoiseInput::bytes() const {
  std::size_t b = na.bytes() + nb.bytes() + tmp_.bytes() + tmp2_.bytes() + tmp3_.bytes();
  for (int c = 0; c < 3; ++c)
    b += mean[c].bytes() + a[c].bytes() + this->b[c].bytes() + dvar[c].bytes() + modA[c].bytes() + modB[c].bytes();
  for (int k = 0; k < kFeatureChannels; ++k) b += fa[k].bytes() + fb[k].bytes() + fvar[k].bytes();
  return b;
}

void DenoiseInput::fill(const Film& film, int threads) {
  width = film.width();
  height = film.height();
  const int w = width, h = height;
  const Film::HalfModel model = film.halfModel();
  halves = model.valid;
  features = film.keepsFeatures();
  const bool sampleVariance = film.keepsVariance();
  for (int c = 0; c < 3; ++c) {
    mean[c].resize(w, h), a[c].resize(w, h), b[c].resize(w, h), dvar[c].resize(w, h);
  }
  na.resize(w, h), nb.resize(w, h);
  tmp_.resize(w, h), tmp2_.resize(w, h);
  split_.resize(std::size_t(w) * std::size_t(h));
  for (int k = 0; k < kFeatureChannels; ++k) {
    if (features) {
      fa[k].resize(w, h), fb[k].resize(w, h), fvar[k].resize(w, h);
    } else {
      fa[k] = fb[k] = fvar[k] = Plane{};
    }
  }
  if (halves) {
    const double e = model.varA + model.varB - 2.0 * model.cov;
    if (e > 0) kA = model.varA / e, kB = model.varB / e, kCov = model.cov / e;
    else kA = kB = 0.5, kCov = 0.0;
  } else {
    // No split: a = b = mean, and dvar holds var(mean) itself (see varMean with alpha 1/2).
    kA = kB = 2.0, kCov = 0.0;
  }

  // Per pixel: the halves, the squared difference D (tmp_, summed over channels) and the i.i.d.
  // expectation of D (dvar per channel, and summed in tmp2_). A pixel without a split adds nothing to
  // either sum.
  forEachTile(w, h, 64, threads, [&](int, const Rect& r, int) {
    for (int y = r.y0; y < r.y1; ++y)
      for (int x = r.x0; x < r.x1; ++x) {
        const std::size_t i = std::size_t(y) * std::size_t(w) + std::size_t(x);
        const Film::Pixel p = film.pixel(x, y);
        const Film::OctaveState o = film.octaveState(x, y);
        const double n = double(p.n);
        const double inv = p.n ? 1.0 / n : 0.0;
        const bool split = halves && p.n >= 2 && o.live >= 0 && o.prefixCount > 0 && p.n > o.prefixCount;
        const double nA = split ? double(o.prefixCount) : 0.5 * n, nB = n - nA;
        na.v[i] = float(nA), nb.v[i] = float(nB);
        float dsum = 0.f, esum = 0.f;
        for (int c = 0; c < 3; ++c) {
          const double m = p.sum[c] * inv;
          mean[c].v[i] = float(m);
          double av = m, bv = m;
          if (split) {
            av = double(o.prefixMean[c]);
            bv = (p.sum[c] - nA * av) / nB;
          }
          a[c].v[i] = float(av), b[c].v[i] = float(bv);
          double e = 0.0;
          if (split && sampleVariance) {
            const double s2 = std::max(0.0, (p.sumSq[c] - p.sum[c] * m) / (n - 1.0));
            e = s2 * (1.0 / nA + 1.0 / nB);
          } else if (split) {
            e = (av - bv) * (av - bv);  // no sample variance: the halves alone (smoothed below)
          }
          dvar[c].v[i] = float(e);
          if (split) {
            dsum += float((av - bv) * (av - bv));
            esum += float(e);
          }
        }
        tmp_.v[i] = dsum, tmp2_.v[i] = esum;
        split_[i] = split;
        if (features) {
          const Film::FeaturePixel f = film.featurePixel(x, y);
          for (int k = 0; k < kFeatureChannels; ++k) {
            const double fm = double(f.sum[k]) * inv;
            double fav = fm, fbv = fm;
            if (split) {
              fav = double(f.prefix[k]);
              fbv = (double(f.sum[k]) - nA * fav) / nB;
            }
            fa[k].v[i] = float(fav), fb[k].v[i] = float(fbv);
            fvar[k].v[i] = p.n >= 2 ? float(std::max(0.0, (double(f.sumSq[k]) - double(f.sum[k]) * fm) / (n - 1.0))) : 0.f;
          }
        }
      }
  });

  estimateVariance(sampleVariance);
  demodulate();
}

void DenoiseInput::estimateVariance(bool sampleVariance) {
  if (!halves) {
    // var(mean) from the neighbourhood: E[M^2] - E[M]^2 over 5x5 (at 1 spp, a sample's variance).
    for (int c = 0; c < 3; ++c) {
      for (std::size_t i = 0; i < mean[c].v.size(); ++i) tmp_.v[i] = mean[c].v[i] * mean[c].v[i];
      boxFilter(tmp_, tmp_, kSpatialRadius, tmp3_);
      boxFilter(mean[c], tmp2_, kSpatialRadius, tmp3_);
      for (std::size_t i = 0; i < dvar[c].v.size(); ++i) dvar[c].v[i] = std::max(0.f, tmp_.v[i] - tmp2_.v[i] * tmp2_.v[i]);
    }
    return;
  }
  if (!sampleVariance) {
    for (int c = 0; c < 3; ++c) boxFilter(dvar[c], dvar[c], kSpatialRadius, tmp3_);
    return;
  }
  // The local ratio of the halves' D to its i.i.d. expectation scales each pixel's i.i.d. value.
  boxFilter(tmp_, tmp_, kCalibrationRadius, tmp3_);
  boxFilter(tmp2_, tmp2_, kCalibrationRadius, tmp3_);
  for (std::size_t i = 0; i < tmp_.v.size(); ++i) {
    const float d = tmp_.v[i], e = tmp2_.v[i];
    if (split_[i] && e > 0.f) {
      const float ratio = d / e;
      for (int c = 0; c < 3; ++c) dvar[c].v[i] *= ratio;
    } else if (!split_[i]) {
      // No halves of its own: the neighbourhood's D.
      for (int c = 0; c < 3; ++c) dvar[c].v[i] = d / 3.f;
    }
  }
}

void DenoiseInput::demodulate() {
  for (int c = 0; c < 3; ++c) modA[c].resize(width, height), modB[c].resize(width, height);
  const std::size_t n = std::size_t(width) * std::size_t(height);
  for (std::size_t i = 0; i < n; ++i) {
    const float al = alpha(i), be = 1.f - al;
    for (int c = 0; c < 3; ++c) {
      const float ma = features ? std::max(fa[c].v[i], 0.f) + kAlbedoFloor : 1.f;
      const float mb = features ? std::max(fb[c].v[i], 0.f) + kAlbedoFloor : 1.f;
      modA[c].v[i] = ma, modB[c].v[i] = mb;
      a[c].v[i] /= ma, b[c].v[i] /= mb;
      mean[c].v[i] = al * a[c].v[i] + be * b[c].v[i];
      const float m = al * ma + be * mb;
      dvar[c].v[i] /= m * m;
    }
  }
}

}  // namespace lucent::denoise
