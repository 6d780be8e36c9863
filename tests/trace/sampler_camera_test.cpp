#include <catch2/catch.hpp>

#include <bit>

#include <glm/gtc/matrix_transform.hpp>
#include <set>

#include "renderer/core/Sampler.h"
#include "renderer/geometry/Camera.h"

using namespace lucent;

TEST_CASE("Owen-scrambled Sobol: power-of-two prefixes of a pixel's samples are (0,m,2)-nets", "[sampler]") {
  Sampler s(SamplerType::Sobol, 42);
  for (int m : {2, 4, 6, 8}) {
    const int n = 1 << m;
    // Every elementary interval of area 1/n (all shapes 2^a x 2^(m-a)) holds exactly one point.
    // The pixel-jitter pair (unshuffled) and a later pair (index-shuffled).
    std::vector<Vec2> first, later;
    for (int i = 0; i < n; ++i) {
      s.start(3, 7, i);
      first.push_back(s.getFirst2D());
      later.push_back(s.get2D());
    }
    for (const std::vector<Vec2>* pts : {&first, &later})
      for (int a = 0; a <= m; ++a) {
        const int nx = 1 << a, ny = 1 << (m - a);
        std::vector<int> count(n, 0);
        for (const Vec2& p : *pts) ++count[int(p.y * ny) * nx + int(p.x * nx)];
        for (int c : count) REQUIRE(c == 1);
      }
  }
}

TEST_CASE("Owen-scrambled Sobol: the unshuffled pixel pair and the later pairs are decorrelated", "[sampler]") {
  // Padding needs the pairs of one sample independent of each other: over a pixel's 256 samples, the
  // correlation of any first-pair coordinate with any coordinate of the next pairs is that of
  // independent uniforms (standard deviation 1/16), averaged over 16 pixels (1/64).
  Sampler s(SamplerType::Sobol, 5);
  const int n = 256, pixels = 16;
  double corr[2][4] = {};
  for (int px = 0; px < pixels; ++px)
    for (int a = 0; a < 2; ++a)
      for (int b = 0; b < 4; ++b) {
        double sa = 0, sb = 0, sab = 0;
        for (int i = 0; i < n; ++i) {
          s.start(px, 1, i);
          const Vec2 f = s.getFirst2D(), p1 = s.get2D(), p2 = s.get2D();
          const float u = f[a], v = b < 2 ? p1[b] : p2[b - 2];
          sa += u, sb += v, sab += double(u) * v;
        }
        // Cov / Var of uniforms (1/12) is the correlation coefficient.
        corr[a][b] += (sab / n - (sa / n) * (sb / n)) * 12.0 / pixels;
      }
  for (auto& row : corr)
    for (double c : row) CHECK(std::abs(c) < 4.0 / 64.0);
}

TEST_CASE("the unstratified dimension is uniform, keeps its place and is a pure function", "[sampler]") {
  Sampler s(SamplerType::Sobol, 11), t(SamplerType::Sobol, 11);
  double sum = 0, sum2 = 0;
  const int n = 1 << 14;
  for (int i = 0; i < n; ++i) {
    s.start(i % 17, i / 17, i);
    t.start(i % 17, i / 17, i);
    s.getFirst2D();
    const float v = s.getUnstratified1D();
    CHECK(v >= 0.f);
    CHECK(v < 1.f);
    sum += v, sum2 += double(v) * v;
    // It takes one dimension: the next pair is get2D's at dimension 3 either way.
    t.getFirst2D();
    t.skip(1);
    REQUIRE(s.get2D() == t.get2D());
  }
  CHECK(sum / n == Approx(0.5).margin(0.01));
  CHECK(sum2 / n - sqr(float(sum / n)) == Approx(1.0 / 12.0).margin(0.005));
}

TEST_CASE("samplers are pure functions of (pixel, index, dimension, seed) and decorrelated across pixels", "[sampler]") {
  for (SamplerType type : {SamplerType::Sobol, SamplerType::Independent}) {
    Sampler a(type, 1), b(type, 1), c(type, 2);
    a.start(5, 5, 1000);
    b.start(5, 5, 1000);
    c.start(5, 5, 1000);
    for (int d = 0; d < 10; ++d) {
      const float va = a.get1D();
      CHECK(va == b.get1D());
      CHECK(va != c.get1D());
      CHECK(va >= 0.f);
      CHECK(va < 1.f);
    }
    // Neighbouring pixels get different points for the same index.
    std::set<float> firsts;
    for (int x = 0; x < 64; ++x) {
      a.start(x, 0, 0);
      firsts.insert(a.get1D());
    }
    CHECK(firsts.size() > 60);
  }
}

// The path tracer draws each step's light and BSDF pairs for a packet of paths at once
// (Sampler::sobolPairs, AVX2 or SSE2); they must be get2D's numbers bit for bit, in both vector codes and
// for any mix of pixels, sample indices and dimensions in the packet, or images would depend on how
// paths are grouped or on the CPU.
TEST_CASE("Sampler::sobolPairs equals get2D at the same dimensions, bit for bit", "[sampler]") {
  Pcg32 rng(5);
  int compared = 0;
  for (int round = 0; round < 400; ++round) {
    const int n = 1 + int(rng.next() % 16);
    Sampler samplers[16];
    int lane[16];
    const std::uint64_t seed = rng.next();
    for (int k = 0; k < n; ++k) {
      // Runs of one pixel (a pixel's samples side by side, sharing the dimension hash) and lone pixels.
      const int x = (rng.next() % 3 == 0) ? int(rng.next() % 7) : 3, y = 5;
      samplers[k] = Sampler(SamplerType::Sobol, seed);
      samplers[k].start(x, y, (rng.next() % 4 == 0) ? rng.next() : std::uint64_t(k + 16 * round));
      samplers[k].skip(int(rng.next() % 40));
      lane[k] = n - 1 - k;  // the packet's slots in another order than the samplers
    }
    const int a = int(rng.next() % 5), b = a + int(rng.next() % 5);
    Vec2 atA[16], atB[16], sseA[16], sseB[16];
    Sampler::sobolPairs(samplers, lane, n, a, b, atA, atB);
    Sampler::sobolPairs(samplers, lane, n, a, b, sseA, sseB, Sampler::Simd::Sse2);
    for (int k = 0; k < n; ++k) {
      REQUIRE(std::bit_cast<std::uint64_t>(sseA[k]) == std::bit_cast<std::uint64_t>(atA[k]));
      REQUIRE(std::bit_cast<std::uint64_t>(sseB[k]) == std::bit_cast<std::uint64_t>(atB[k]));
      Sampler sa = samplers[lane[k]], sb = samplers[lane[k]];
      sa.skip(a);
      sb.skip(b);
      const Vec2 ea = sa.get2D(), eb = sb.get2D();
      REQUIRE(std::bit_cast<std::uint64_t>(atA[k]) == std::bit_cast<std::uint64_t>(ea));
      REQUIRE(std::bit_cast<std::uint64_t>(atB[k]) == std::bit_cast<std::uint64_t>(eb));
      ++compared;
    }
  }
  CHECK(compared > 2000);
  INFO("AVX2 on this CPU: " << Sampler::hasAvx2());
}

TEST_CASE("sampler mean and variance of one dimension are uniform's", "[sampler]") {
  for (SamplerType type : {SamplerType::Sobol, SamplerType::Independent}) {
    Sampler s(type, 9);
    double sum = 0, sum2 = 0;
    const int n = 1 << 14;
    for (int i = 0; i < n; ++i) {
      s.start(i % 13, i / 13, i);
      s.get2D();
      const float v = s.get1D();
      sum += v, sum2 += double(v) * v;
    }
    CHECK(sum / n == Approx(0.5).margin(0.01));
    CHECK(sum2 / n - sqr(float(sum / n)) == Approx(1.0 / 12.0).margin(0.005));
  }
}

TEST_CASE("camera: perspective projection equals the OpenGL matrix, rays and matrices agree", "[camera]") {
  CameraDesc d;
  d.position = {1, 2, 3};
  d.look_at = {0, 0, 0};
  d.up = {0, 1, 0};
  d.fov_y = 50;
  d.near = 0.1f;
  d.far = 100.f;
  const Camera cam(d, 320, 200);
  const Mat4 gl = glm::perspectiveRH_NO(glm::radians(50.f), 320.f / 200.f, 0.1f, 100.f);
  for (int c = 0; c < 4; ++c)
    for (int r = 0; r < 4; ++r) CHECK(cam.projection()[c][r] == Approx(gl[c][r]).margin(1e-5));
  const Mat4 view = glm::lookAtRH(d.position, d.look_at, d.up);
  for (int c = 0; c < 4; ++c)
    for (int r = 0; r < 4; ++r) CHECK(cam.view()[c][r] == Approx(view[c][r]).margin(1e-5));
  // A point on the ray through film position (px, py) projects back to that position; (0,0) is top-left.
  for (Vec2 px : {Vec2(0.5f, 0.5f), Vec2(319.5f, 10.f), Vec2(160.f, 100.f), Vec2(3.f, 199.f)}) {
    const Ray ray = cam.generateRay(px.x, px.y);
    const Vec4 clip = cam.projection() * cam.view() * Vec4(ray.at(7.f), 1.f);
    const Vec2 ndc(clip.x / clip.w, clip.y / clip.w);
    CHECK((ndc.x * 0.5f + 0.5f) * 320.f == Approx(px.x).margin(1e-2));
    CHECK((0.5f - ndc.y * 0.5f) * 200.f == Approx(px.y).margin(1e-2));
  }
}

TEST_CASE("camera: orthographic rays are parallel and span height, up parallel to view does not NaN", "[camera]") {
  CameraDesc d;
  d.type = CameraType::Orthographic;
  d.position = {0, 5, 0};
  d.look_at = {0, 0, 0};
  d.up = {0, 1, 0};  // parallel to the view direction
  d.height = 4.f;
  const Camera cam(d, 10, 10);
  const Ray a = cam.generateRay(0, 0), b = cam.generateRay(10, 10);
  CHECK(isFinite(a.o));
  CHECK(isFinite(a.d));
  CHECK(a.d == b.d);
  CHECK(glm::length(a.o - b.o) == Approx(4.f * std::sqrt(2.f)));
  for (int c = 0; c < 4; ++c)
    for (int r = 0; r < 4; ++r) {
      CHECK(std::isfinite(cam.view()[c][r]));
      CHECK(std::isfinite(cam.projection()[c][r]));
    }
  const Mat4 gl = glm::orthoRH_NO(-2.f, 2.f, -2.f, 2.f, d.near, d.far);
  for (int c = 0; c < 4; ++c)
    for (int r = 0; r < 4; ++r) CHECK(cam.projection()[c][r] == Approx(gl[c][r]).margin(1e-5));
}
