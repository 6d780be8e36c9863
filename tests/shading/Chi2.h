#pragma once
// Chi-square goodness-of-fit of a direction sampler against its density, as pbrt-v4 (bsdfs_test.cpp)
// and Mitsuba (chi2.py) test their BSDFs: bin samples on a (theta, phi) grid over the sphere, integrate
// the pdf over every cell numerically (Simpson), pool cells with small expected counts, and compute the
// p-value of the chi-square statistic.
#include <algorithm>
#include <cmath>
#include <functional>
#include <numeric>
#include <optional>
#include <string>
#include <vector>

#include "renderer/core/Math.h"

namespace lucent::test {

// Regularized upper incomplete gamma Q(a, x) (series for x < a+1, Lentz continued fraction otherwise).
inline double gammaQ(double a, double x) {
  if (x <= 0.0) return 1.0;
  const double lga = std::lgamma(a);
  if (x < a + 1.0) {
    double sum = 1.0 / a, term = sum, ap = a;
    for (int i = 0; i < 10000; ++i) {
      ap += 1.0;
      term *= x / ap;
      sum += term;
      if (std::abs(term) < std::abs(sum) * 1e-15) break;
    }
    return 1.0 - sum * std::exp(-x + a * std::log(x) - lga);
  }
  const double tiny = 1e-300;
  double b = x + 1.0 - a, c = 1.0 / tiny, d = 1.0 / b, h = d;
  for (int i = 1; i < 10000; ++i) {
    const double an = -i * (i - a);
    b += 2.0;
    d = an * d + b;
    if (std::abs(d) < tiny) d = tiny;
    c = b + an / c;
    if (std::abs(c) < tiny) c = tiny;
    d = 1.0 / d;
    const double del = d * c;
    h *= del;
    if (std::abs(del - 1.0) < 1e-15) break;
  }
  return std::exp(-x + a * std::log(x) - lga) * h;
}

struct Chi2Result {
  double pValue = 0.0;
  bool ok = false;
  std::string message;
};

inline Vec3 sphericalDirection(double theta, double phi) {
  return Vec3(float(std::sin(theta) * std::cos(phi)), float(std::sin(theta) * std::sin(phi)), float(std::cos(theta)));
}

// sample(): a direction or nullopt (failed samples are simply not binned). pdf(w): solid-angle density.
inline Chi2Result chi2Test(const std::function<std::optional<Vec3>()>& sample, const std::function<double(const Vec3&)>& pdf,
                           int sampleCount, double significance, int thetaRes = 40, int phiRes = 80,
                           int simpson = 8, int refine = 0) {
  const int cells = thetaRes * phiRes;
  std::vector<double> observed(cells, 0.0), expected(cells, 0.0);
  for (int i = 0; i < sampleCount; ++i) {
    const auto w = sample();
    if (!w) continue;
    const double theta = std::acos(std::clamp(double(w->z), -1.0, 1.0));
    double phi = std::atan2(double(w->y), double(w->x));
    if (phi < 0) phi += 2.0 * M_PI;
    const int ti = std::clamp(int(theta / M_PI * thetaRes), 0, thetaRes - 1);
    const int pi = std::clamp(int(phi / (2.0 * M_PI) * phiRes), 0, phiRes - 1);
    observed[ti * phiRes + pi] += 1.0;
  }
  // Expected counts: N * integral over the cell of pdf(w) sin(theta) dtheta dphi (2D Simpson).
  const double dT = M_PI / thetaRes, dP = 2.0 * M_PI / phiRes;
  auto integrate = [&](int ti, int pi, int m) {
    double acc = 0.0;
    for (int a = 0; a <= m; ++a) {
      const double wa = (a == 0 || a == m) ? 1.0 : (a % 2 ? 4.0 : 2.0);
      // Endpoints nudged into the cell: the pdf of an opaque BSDF jumps to zero at the horizon, which is
      // a row boundary, and the cell below must not see the value just above it.
      const double fa = a == 0 ? 1e-6 : (a == m ? 1.0 - 1e-6 : double(a) / m);
      const double theta = (ti + fa) * dT;
      for (int b = 0; b <= m; ++b) {
        const double wb = (b == 0 || b == m) ? 1.0 : (b % 2 ? 4.0 : 2.0);
        const double phi = (pi + double(b) / m) * dP;
        acc += wa * wb * pdf(sphericalDirection(theta, phi)) * std::sin(theta);
      }
    }
    return acc * (dT / (3.0 * m)) * (dP / (3.0 * m)) * sampleCount;
  };
  for (int ti = 0; ti < thetaRes; ++ti)
    for (int pi = 0; pi < phiRes; ++pi) {
      // Refine the rule (doubling) until two successive estimates agree to well below the cell's Poisson
      // noise: narrow lobes and grazing Jacobians need it only in a few cells.
      double e = integrate(ti, pi, simpson);
      for (int m = 2 * simpson; m <= refine; m *= 2) {
        const double finer = integrate(ti, pi, m);
        const bool converged = std::abs(finer - e) < 0.02 * std::sqrt(std::max(finer, 1.0));
        e = finer;
        if (converged) break;
      }
      expected[ti * phiRes + pi] = e;
    }
  // Pool low-expectation cells (pbrt's Chi2Test); mass where the pdf is zero is an error.
  std::vector<int> order(cells);
  std::iota(order.begin(), order.end(), 0);
  std::sort(order.begin(), order.end(), [&](int a, int b) { return expected[a] < expected[b]; });
  const double minExp = 5.0;
  double pooledO = 0, pooledE = 0, chsq = 0;
  int pooledCells = 0, dof = 0;
  Chi2Result r;
  for (int idx : order) {
    if (expected[idx] == 0.0) {
      if (observed[idx] > sampleCount * 1e-5) {
        r.message = "samples in a cell of zero density: " + std::to_string(observed[idx]);
        return r;
      }
      continue;
    }
    if (expected[idx] < minExp) {
      pooledO += observed[idx];
      pooledE += expected[idx];
      ++pooledCells;
    } else if (pooledCells > 0 && pooledE < minExp) {
      pooledO += observed[idx];
      pooledE += expected[idx];
      ++pooledCells;
    } else {
      const double d = observed[idx] - expected[idx];
      chsq += d * d / expected[idx];
      ++dof;
    }
  }
  if (pooledCells > 0) {
    const double d = pooledO - pooledE;
    chsq += d * d / std::max(pooledE, 1e-300);
    ++dof;
  }
  dof -= 1;
  if (dof <= 0) {
    r.message = "too few cells (" + std::to_string(dof) + " degrees of freedom)";
    return r;
  }
  r.pValue = gammaQ(0.5 * dof, 0.5 * chsq);
  r.ok = r.pValue > significance;
  r.message = "chi2 = " + std::to_string(chsq) + ", dof = " + std::to_string(dof) + ", p = " + std::to_string(r.pValue);
  return r;
}

// Sidak-corrected per-test significance for `tests` tests at overall level alpha.
inline double sidak(double alpha, int tests) { return 1.0 - std::pow(1.0 - alpha, 1.0 / tests); }

}  // namespace lucent::test
