#include <catch2/catch.hpp>

#include "renderer/core/Error.h"
#include "renderer/geometry/MeshProcessing.h"

using namespace lucent;

TEST_CASE("dropDegenerateTriangles removes and counts every kind of degenerate", "[degenerate]") {
  TriangleMesh m;
  const float nan = std::nanf("");
  m.positions = {
      {0, 0, 0}, {1, 0, 0}, {0, 1, 0},           // 0-2: a good triangle
      {2, 2, 2}, {3, 3, 3}, {4, 4, 4},           // 3-5: collinear
      {nan, 0, 0}, {kInfinity, 0, 0}, {1e30f, 0, 0},  // 6-8: NaN, Inf, beyond the coordinate limit
      {0, 0, 1}, {1, 0, 1}, {0.5f, 1e-4f, 1},    // 9-11: thin (height/base 1e-4) but valid
      {0.1f, 0.1f, 0}, {0.2f, 0.2f, 0}, {0.3f, 0.3f, 0},  // 12-14: collinear up to float rounding
  };
  m.indices = {0, 1, 2,    // kept
               0, 0, 1,    // repeated index
               3, 4, 5,    // collinear
               6, 1, 2,    // NaN
               0, 7, 2,    // Inf
               0, 1, 8,    // 1e30
               9, 10, 11,  // kept
               12, 13, 14, // collinear after rounding
               2, 1, 2};   // repeated index
  const std::size_t dropped = dropDegenerateTriangles(m);
  CHECK(dropped == 7);
  CHECK(m.indices == std::vector<std::uint32_t>{0, 1, 2, 9, 10, 11});
  CHECK(m.positions.size() == 15);  // vertices are kept: indices stay valid for the caller
  CHECK(dropDegenerateTriangles(m) == 0);

  TriangleMesh bad;
  bad.positions = {{0, 0, 0}};
  bad.indices = {0, 0, 5};
  CHECK_THROWS_AS(dropDegenerateTriangles(bad), Error);
  bad.indices = {0, 0};
  CHECK_THROWS_AS(dropDegenerateTriangles(bad), Error);
}
