#include <catch2/catch.hpp>

#include <cmath>

#include "renderer/core/Error.h"
#include "renderer/image/Metrics.h"

using namespace lucent;

TEST_CASE("relative RMSE uses the error estimate's denominators", "[metrics]") {
  Image ref = Image::make(2, 1), a = Image::make(2, 1);
  ref.set(0, 0, Color(1.f));
  ref.set(1, 0, Color(0.f));
  a.set(0, 0, Color(1.1f));
  a.set(1, 0, Color(0.1f));
  const double e0 = double(1.1f - 1.f) * double(1.1f - 1.f) / 1.01, e1 = double(0.1f) * double(0.1f) / 0.01;
  CHECK(relativeRmse(a, ref) == Approx(std::sqrt((3 * e0 + 3 * e1) / 6.0)).epsilon(1e-9));
  CHECK(relativeRmse(ref, ref) == 0.0);
  CHECK(maxAbsDiff(a, ref) == Approx(0.1).epsilon(1e-6));
  CHECK(meanValue(ref) == Approx(0.5));
  CHECK(rmse(a, ref) == Approx(std::sqrt((3 * 0.01 + 3 * 0.01) / 6.0)).epsilon(1e-5));
  CHECK_THROWS_AS(relativeRmse(a, Image::make(1, 1)), Error);
}

TEST_CASE("non-finite pixels are counted, and a NaN difference is never hidden", "[metrics]") {
  Image img = Image::make(3, 1);
  img.set(0, 0, Color(std::nanf(""), 0.f, 0.f));
  img.set(2, 0, Color(0.f, 0.f, INFINITY));
  CHECK(countNonFinite(img) == 2);
  CHECK(std::isinf(maxAbsDiff(img, Image::make(3, 1))));
}
