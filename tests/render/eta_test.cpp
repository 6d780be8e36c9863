// The target_error ETA model (renderer/render/Eta.h) on synthetic pass logs: what it must get exactly
// (a job converging as spp^-1/2, the Monte Carlo rate) and how it reads a trend.
#include <catch2/catch.hpp>

#include <cmath>
#include <vector>

#include "renderer/render/Eta.h"

using namespace lucent;

namespace {

// Passes at 1, 2, 4, ..., `upTo` spp whose error is c * spp^-k, rendered at `secondsPerSpp`.
std::vector<PassReport> powerLawLog(double c, double k, std::uint64_t upTo, double secondsPerSpp) {
  std::vector<PassReport> passes;
  passes.push_back({1, secondsPerSpp, INFINITY});  // one sample: no variance estimate yet
  for (std::uint64_t s = 2; s <= upTo; s *= 2)
    passes.push_back({s, double(s) * secondsPerSpp, c * std::pow(double(s), -k)});
  return passes;
}

}  // namespace

TEST_CASE("a job converging as spp^-1/2 is predicted to the sample", "[eta]") {
  const double r = 0.01, c = 0.5;
  const std::vector<PassReport> passes = powerLawLog(c, 0.5, 64, r);
  const double target = 0.01;  // reached at (c / target)^2 = 2500 spp
  const std::optional<double> eta = targetErrorEta(passes, target, r);
  REQUIRE(eta);
  CHECK(*eta == Approx((2500.0 - 64.0) * r).epsilon(1e-9));
}

TEST_CASE("a steeper or shallower trend moves the ETA, halfway towards the Monte Carlo rate", "[eta]") {
  const double r = 0.01, target = 0.01;
  const auto sppAt = [&](double k) {
    const std::vector<PassReport> passes = powerLawLog(0.5, k, 64, r);
    const double e64 = passes.back().error;
    const std::optional<double> eta = targetErrorEta(passes, target, r);
    REQUIRE(eta);
    const double spp = 64.0 + *eta / r;
    // Between the spp^-1/2 extrapolation and the local trend's own.
    const double atHalf = 64.0 * std::pow(e64 / target, 2.0), atLocal = 64.0 * std::pow(e64 / target, 1.0 / k);
    CHECK(spp >= std::min(atHalf, atLocal) * (1 - 1e-9));
    CHECK(spp <= std::max(atHalf, atLocal) * (1 + 1e-9));
    CHECK(spp == Approx(64.0 * std::pow(e64 / target, 1.0 / (0.5 + 0.5 * (k - 0.5)))).epsilon(1e-9));
    return spp;
  };
  const double stratified = sppAt(0.7), heavyTailed = sppAt(0.4);
  CHECK(stratified < 64.0 * std::pow(0.5 * std::pow(64.0, -0.7) / target, 2.0));
  CHECK(heavyTailed > 64.0 * std::pow(0.5 * std::pow(64.0, -0.4) / target, 2.0));
}

TEST_CASE("the trend is read from power-of-two passes and the passes between them only move the start", "[eta]") {
  const double r = 0.01, target = 0.01;
  std::vector<PassReport> passes = powerLawLog(0.5, 0.7, 64, r);
  // A pass of 40 spp more, whose estimate the film extrapolates from the 64-spp net as spp^-1/2: its
  // flatter step must not be taken for the trend.
  const double e104 = passes.back().error * std::sqrt(64.0 / 104.0);
  passes.push_back({104, 104 * r, e104});
  const std::optional<double> eta = targetErrorEta(passes, target, r);
  REQUIRE(eta);
  const double k = 0.5 + 0.5 * (0.7 - 0.5);
  CHECK(104.0 + *eta / r == Approx(104.0 * std::pow(e104 / target, 1.0 / k)).epsilon(1e-9));
}

TEST_CASE("no ETA before a trend exists or while the error does not fall and 0 at the target", "[eta]") {
  const double r = 0.01;
  CHECK_FALSE(targetErrorEta({}, 0.01, r));
  CHECK_FALSE(targetErrorEta(powerLawLog(0.5, 0.5, 4, r), 0.01, r));  // 2 spp is too noisy to count
  CHECK(targetErrorEta(powerLawLog(0.5, 0.5, 8, r), 0.01, r));
  CHECK_FALSE(targetErrorEta(powerLawLog(0.5, 0.0, 64, r), 0.01, r));
  CHECK(*targetErrorEta(powerLawLog(0.5, 0.5, 64, r), 0.5 / 8.0 * (1 + 1e-12), r) == 0.0);  // 64 spp: 0.5/8
}
