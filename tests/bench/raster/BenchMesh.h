#pragma once
// The benchmark mesh, generated identically by bench_raster (Lucent) and bench_osmesa (llvmpipe): a
// finely tessellated unit sphere (nLat x nLon quads, two triangles each except at the poles) with
// analytic normals, seen by the same camera and lit by the same directional light.
#include <cmath>
#include <cstdint>
#include <vector>

struct BenchMesh {
  std::vector<float> positions, normals;  // 3 per vertex
  std::vector<std::uint32_t> indices;     // 3 per triangle
  std::size_t triangles() const { return indices.size() / 3; }
};

// About `target` triangles.
inline BenchMesh makeBenchSphere(std::size_t target) {
  const int nLon = int(std::lround(std::sqrt(double(target)))), nLat = nLon / 2;
  BenchMesh m;
  const double pi = 3.14159265358979323846;
  for (int i = 0; i <= nLat; ++i) {
    const double th = pi * i / nLat;
    for (int j = 0; j <= nLon; ++j) {
      const double ph = 2 * pi * j / nLon;
      const float n[3] = {float(std::sin(th) * std::cos(ph)), float(std::cos(th)), float(std::sin(th) * std::sin(ph))};
      for (int k = 0; k < 3; ++k) m.positions.push_back(n[k]), m.normals.push_back(n[k]);
    }
  }
  auto id = [&](int i, int j) { return std::uint32_t(i * (nLon + 1) + j); };
  for (int i = 0; i < nLat; ++i)
    for (int j = 0; j < nLon; ++j) {
      const std::uint32_t a = id(i, j), b = id(i, j + 1), c = id(i + 1, j), d = id(i + 1, j + 1);
      if (i != 0) m.indices.insert(m.indices.end(), {a, b, c});
      if (i != nLat - 1) m.indices.insert(m.indices.end(), {b, d, c});
    }
  return m;
}

// Shared view: camera at (0, 0, 2.6) looking at the origin, fov_y 45 degrees, near 0.1, far 100 (the
// sphere fills most of the 1024^2 frame); directional light travelling along kLightDir.
inline constexpr float kBenchEye[3] = {0.f, 0.f, 2.6f};
inline constexpr float kBenchFov = 45.f;
inline constexpr float kLightDir[3] = {-0.4f, -0.6f, -0.69282f};  // normalized
