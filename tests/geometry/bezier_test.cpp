#include <catch2/catch.hpp>

#include <random>

#include "renderer/geometry/Bezier.h"

using namespace lucent;

namespace {
std::vector<DVec3> randomControlPoints(std::mt19937& rng, int count) {
  std::uniform_real_distribution<double> u(-10.0, 10.0);
  std::vector<DVec3> cp(static_cast<std::size_t>(count));
  for (auto& p : cp) p = DVec3(u(rng), u(rng), u(rng));
  return cp;
}
}  // namespace

TEST_CASE("bezier interpolates its end control points", "[bezier]") {
  std::mt19937 rng(1);
  for (int n = 1; n <= 12; ++n) {
    const auto cp = randomControlPoints(rng, n + 1);
    // de Casteljau at 0 and 1 is exact: every interpolation step keeps one side untouched.
    CHECK(bezier::evaluate(cp, 0.0) == cp.front());
    CHECK(bezier::evaluate(cp, 1.0) == cp.back());
  }
  // Degree 0: the constant curve.
  CHECK(bezier::evaluate(std::vector<DVec3>{DVec3(1, 2, 3)}, 0.3) == DVec3(1, 2, 3));
  CHECK_THROWS_AS(bezier::evaluate(std::vector<DVec3>{}, 0.5), Error);
}

TEST_CASE("de Casteljau equals the Bernstein form to 1e-12", "[bezier]") {
  std::mt19937 rng(2);
  double worst = 0;
  for (int n = 1; n <= 15; ++n) {
    const auto cp = randomControlPoints(rng, n + 1);
    for (int i = 0; i <= 64; ++i) {
      const double t = i / 64.0;
      const DVec3 a = bezier::evaluate(cp, t), b = bezier::evaluateBernstein(cp, t);
      worst = std::max(worst, glm::length(a - b) / 10.0);  // relative to the control-point magnitude
    }
  }
  CHECK(worst < 1e-12);
  // And a hand-computed value: the quadratic (0, 0), (1, 2), (2, 0) at t = 1/4 is (1/2, 3/4).
  const std::vector<glm::dvec2> q{{0, 0}, {1, 2}, {2, 0}};
  CHECK(glm::length(bezier::evaluate(q, 0.25) - glm::dvec2(0.5, 0.75)) < 1e-15);
  CHECK(bezier::binomial(10, 3) == 120.0);
  CHECK(bezier::binomial(40, 20) == 137846528820.0);
}

TEST_CASE("bezier curve stays inside the convex hull of its control points", "[bezier]") {
  std::mt19937 rng(3);
  std::normal_distribution<double> g;
  for (int n = 2; n <= 9; ++n) {
    const auto cp = randomControlPoints(rng, n + 1);
    for (int i = 0; i <= 50; ++i) {
      const DVec3 p = bezier::evaluate(cp, i / 50.0);
      // Inside the hull <=> for every direction d, min d.P_i <= d.p <= max d.P_i.
      for (int k = 0; k < 100; ++k) {
        const DVec3 d = glm::normalize(DVec3(g(rng), g(rng), g(rng)));
        double lo = 1e300, hi = -1e300;
        for (const DVec3& c : cp) lo = std::min(lo, glm::dot(c, d)), hi = std::max(hi, glm::dot(c, d));
        REQUIRE(glm::dot(p, d) >= lo - 1e-12);
        REQUIRE(glm::dot(p, d) <= hi + 1e-12);
      }
    }
  }
}

TEST_CASE("splitting at t gives two curves tracing the same points", "[bezier]") {
  std::mt19937 rng(4);
  std::uniform_real_distribution<double> u01(0.05, 0.95);
  for (int n = 1; n <= 10; ++n) {
    const auto cp = randomControlPoints(rng, n + 1);
    const double t = u01(rng);
    const auto [left, right] = bezier::split(cp, t);
    REQUIRE(left.size() == cp.size());
    REQUIRE(right.size() == cp.size());
    CHECK(glm::length(left.back() - bezier::evaluate(cp, t)) < 1e-12);
    CHECK(left.back() == right.front());
    for (int i = 0; i <= 40; ++i) {
      const double s = i / 40.0;
      CHECK(glm::length(bezier::evaluate(left, s) - bezier::evaluate(cp, t * s)) < 1e-11);
      CHECK(glm::length(bezier::evaluate(right, s) - bezier::evaluate(cp, t + (1 - t) * s)) < 1e-11);
    }
  }
}

TEST_CASE("bezier derivative matches finite differences - tangent survives repeated end points", "[bezier]") {
  std::mt19937 rng(5);
  const auto cp = randomControlPoints(rng, 6);
  const auto d = bezier::derivative(cp);
  REQUIRE(d.size() == 5);
  for (double t : {0.1, 0.37, 0.5, 0.9}) {
    const double h = 1e-6;
    const DVec3 fd = (bezier::evaluate(cp, t + h) - bezier::evaluate(cp, t - h)) / (2 * h);
    CHECK(glm::length(bezier::evaluate(d, t) - fd) < 1e-6 * glm::length(fd) + 1e-6);
  }
  // P0 == P1: C'(0) = 0, the tangent is the limit direction P2 - P0; P2 == P3 likewise at t = 1.
  const std::vector<Vec3> c{{0, 0, 0}, {0, 0, 0}, {1, 1, 0}, {2, 0, 0}};
  CHECK(glm::length(bezier::tangent(c, 0.f) - glm::normalize(Vec3(1, 1, 0))) < 1e-6f);
  const std::vector<Vec3> e{{0, 0, 0}, {1, 1, 0}, {2, 0, 0}, {2, 0, 0}};
  CHECK(glm::length(bezier::tangent(e, 1.f) - glm::normalize(Vec3(1, -1, 0))) < 1e-6f);
  // A single repeated point has no tangent.
  CHECK(bezier::tangent(std::vector<Vec3>{{1, 1, 1}, {1, 1, 1}}, 0.5f) == Vec3(0.f));
}
