// Geometry processing timings on ~1 M-triangle meshes (median of 3 runs). Prints figures, asserts nothing.
//   bench_geometry [runs]
#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <ctime>
#include <random>
#include <vector>

#include "renderer/geometry/MeshProcessing.h"
#include "renderer/geometry/MeshTopology.h"

using namespace lucent;

namespace {

// Bumpy closed torus with n x m quads (2 n m triangles), uvs = (i/n, j/m) with seam vertices split.
TriangleMesh bumpyTorus(int n, int m) {
  TriangleMesh t;
  std::mt19937 rng(11);
  std::uniform_real_distribution<float> noise(-0.002f, 0.002f);
  for (int i = 0; i < n; ++i)
    for (int j = 0; j < m; ++j) {
      const float u = 2 * kPi * float(i) / float(n), v = 2 * kPi * float(j) / float(m);
      const float r = 0.35f + 0.03f * std::sin(7 * u) * std::cos(5 * v) + noise(rng);
      t.positions.emplace_back((1 + r * std::cos(v)) * std::cos(u), (1 + r * std::cos(v)) * std::sin(u), r * std::sin(v));
      t.uvs.emplace_back(float(i) / float(n), float(j) / float(m));
    }
  auto id = [&](int i, int j) { return std::uint32_t((i % n) * m + (j % m)); };
  for (int i = 0; i < n; ++i)
    for (int j = 0; j < m; ++j)
      for (auto k : {id(i, j), id(i + 1, j), id(i + 1, j + 1), id(i, j), id(i + 1, j + 1), id(i, j + 1)}) t.indices.push_back(k);
  t.normals = computeVertexNormals(t.positions, t.indices);
  return t;
}

struct Timing {
  double wall, cpu;  // medians, seconds; cpu = process CPU time (robust when the machine is shared)
};

template <typename F>
Timing median(int runs, F&& f) {
  std::vector<double> w, c;
  for (int r = 0; r < runs; ++r) {
    const auto t0 = std::chrono::steady_clock::now();
    const std::clock_t c0 = std::clock();
    f();
    c.push_back(double(std::clock() - c0) / CLOCKS_PER_SEC);
    w.push_back(std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count());
  }
  std::sort(w.begin(), w.end());
  std::sort(c.begin(), c.end());
  return {w[w.size() / 2], c[c.size() / 2]};
}

}  // namespace

int main(int argc, char** argv) {
  const int runs = argc > 1 ? std::max(1, std::atoi(argv[1])) : 3;

  const TriangleMesh coarse = bumpyTorus(250, 125);  // 62 500 triangles -> 2 levels -> 1 000 000
  TriangleMesh fine;
  const Timing tSub = median(runs, [&] { fine = loopSubdivide(coarse, 2); });
  std::printf("loop subdivision   %zu -> %zu triangles (%zu vertices, 2 levels): wall %.3f s, cpu %.3f s (median of %d)\n",
              coarse.triangleCount(), fine.triangleCount(), fine.positions.size(), tSub.wall, tSub.cpu, runs);

  const TriangleMesh big = bumpyTorus(1000, 500);  // 1 000 000 triangles
  TriangleMesh small;
  const Timing tQem = median(runs, [&] { small = simplifyQem(big, 0.1f); });
  std::printf("qem simplification %zu -> %zu triangles (keep 0.1): wall %.3f s, cpu %.3f s (median of %d)\n",
              big.triangleCount(), small.triangleCount(), tQem.wall, tQem.cpu, runs);

  TriangleMesh copy;
  const Timing tDrop = median(runs, [&] {
    copy = big;
    dropDegenerateTriangles(copy);
  });
  std::printf("dropDegenerateTriangles on %zu triangles (incl. copy): wall %.3f s, cpu %.3f s\n", big.triangleCount(),
              tDrop.wall, tDrop.cpu);

  const Timing tCurve = median(runs, [&] {
    copy = curveToMesh({{0, 0, 0}, {1, 2, 0}, {3, -1, 1}, {4, 0, 0}}, 0.05f, 20000, 24);
  });
  std::printf("curveToMesh 20000 segments x 24 sides (%zu triangles): wall %.3f s, cpu %.3f s\n", copy.triangleCount(),
              tCurve.wall, tCurve.cpu);
  return 0;
}
