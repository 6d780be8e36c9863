// The rasterization core on its own (TileRasterizer with test shaders): fill rule, MSAA coverage,
// homogeneous clipping, reversed depth, perspective-correct interpolation.
#include <catch2/catch.hpp>

#include <glm/gtc/matrix_transform.hpp>

#include <cmath>
#include <vector>

#include "renderer/raster/TileRasterizer.h"

using namespace lucent;
using namespace lucent::raster;

namespace {

// Counts every sample write (depth test off): a sample written twice is a double hit.
struct CountShader {
  static constexpr bool kNeedsBary = false;
  std::vector<int>* count;
  int width, S;
  void beginTile(TileContext&) {}
  void quad(const Quad& q, TileContext&) {
    for (int p = 0; p < 4; ++p)
      for (int s = 0; s < S; ++s)
        if (q.mask[p] >> s & 1u) ++(*count)[(std::size_t(q.y + (p >> 1)) * width + q.x + (p & 1)) * S + s];
  }
  void endTile(TileContext&) {}
};

// Writes the triangle index into an id buffer per sample and the barycentrics per pixel.
struct IdShader {
  static constexpr bool kNeedsBary = true;
  std::vector<int>* id;       // per sample
  std::vector<Vec3>* bary;    // per pixel (last writer)
  std::vector<Vec3>* affine;  // per pixel: screen-space (non perspective) weights, unclipped triangles
  int width, S;
  void beginTile(TileContext&) {}
  void quad(const Quad& q, TileContext&) {
    for (int p = 0; p < 4; ++p) {
      if (!q.mask[p]) continue;
      const int X = q.x + (p & 1), Y = q.y + (p >> 1);
      for (int s = 0; s < S; ++s)
        if (q.mask[p] >> s & 1u) (*id)[(std::size_t(Y) * width + X) * S + s] = int(q.tri->prim);
      if (bary) (*bary)[std::size_t(Y) * width + X] = q.bary[p];
      if (affine) {
        const SetupTriangle& t = *q.tri;
        const double cx = X * 256.0 + 128.0, cy = Y * 256.0 + 128.0;
        double e[3];
        for (int i = 0; i < 3; ++i) {
          const int a = (i + 1) % 3, b = (i + 2) % 3;
          e[i] = double(t.x[b] - t.x[a]) * (cy - t.y[a]) - double(t.y[b] - t.y[a]) * (cx - t.x[a]);
        }
        const double sum = e[0] + e[1] + e[2];
        Vec3 w(float(e[0] / sum), float(e[1] / sum), float(e[2] / sum));
        if (t.swapped) std::swap(w.y, w.z);
        (*affine)[std::size_t(Y) * width + X] = w;
      }
    }
  }
  void endTile(TileContext&) {}
};

// Screen pixel -> NDC for an identity "camera" (clip = (ndc, 0, 1)).
Vec4 ndcOf(double px, double py, int w, int h) {
  return Vec4(float(2.0 * px / w - 1.0), float(1.0 - 2.0 * py / h), 0.f, 1.f);
}

}  // namespace

TEST_CASE("raster_fill_rule_fan: shared edges are covered exactly once", "[raster][fill]") {
  const int W = 128, H = 96;
  for (int msaa : {1, 4, 16}) {
    std::vector<Vec4> clip;
    std::vector<std::uint32_t> idx;
    // A fan of 64 triangles around a centre that lies exactly on a pixel centre (many edges through
    // sample positions), plus a split quad covering the whole screen drawn afterwards on its own.
    const double cx = 40.5, cy = 40.5, R = 37.3;
    clip.push_back(ndcOf(cx, cy, W, H));
    for (int k = 0; k < 64; ++k) {
      const double a = 2.0 * M_PI * k / 64.0;
      clip.push_back(ndcOf(cx + R * std::cos(a), cy + R * std::sin(a), W, H));
    }
    for (std::uint32_t k = 0; k < 64; ++k) idx.insert(idx.end(), {0u, 1u + k, 1u + (k + 1) % 64});
    // A grid of 12x9 cells of 8x8 pixels with vertices on pixel corners and centres, split along
    // alternating diagonals, covering the second screen (drawn in a second run).
    std::vector<Vec4> gclip;
    std::vector<std::uint32_t> gidx;
    const int GX = 16, GY = 12;
    for (int j = 0; j <= GY; ++j)
      for (int i = 0; i <= GX; ++i) gclip.push_back(ndcOf(i * W / double(GX), j * H / double(GY), W, H));
    for (int j = 0; j < GY; ++j)
      for (int i = 0; i < GX; ++i) {
        const std::uint32_t a = j * (GX + 1) + i, b = a + 1, c = a + GX + 1, d = c + 1;
        if ((i + j) % 2)
          gidx.insert(gidx.end(), {a, b, d, a, d, c});
        else
          gidx.insert(gidx.end(), {a, b, c, b, d, c});
      }
    TileRasterizer tr(W, H, msaa, 1024);
    tr.setDepthTest(false);
    const int S = tr.samples();
    Counters counters;
    // Fan.
    std::vector<int> count(std::size_t(W) * H * S, 0);
    CountShader sh{&count, W, S};
    tr.geometry({clip.data(), idx.data(), idx.size() / 3}, Vec2(0.f), false, false, counters);
    tr.rasterize(sh, counters);
    int maxCount = 0, inside = 0, missed = 0;
    const SamplePattern pat = tr.pattern();
    for (int y = 0; y < H; ++y)
      for (int x = 0; x < W; ++x)
        for (int s = 0; s < S; ++s) {
          const int c = count[(std::size_t(y) * W + x) * S + s];
          maxCount = std::max(maxCount, c);
          const double sx = x + 0.5 + pat.dx[s] / 16.0, sy = y + 0.5 + pat.dy[s] / 16.0;
          // Strictly inside the 64-gon's inscribed circle: must be covered.
          if (std::hypot(sx - cx, sy - cy) < R * std::cos(M_PI / 64) - 0.01) {
            ++inside;
            if (c != 1) ++missed;
          }
        }
    CHECK(maxCount == 1);
    CHECK(missed == 0);
    CHECK(inside > 3000 * S);
    // Grid + split quads: every sample of the screen exactly once.
    std::fill(count.begin(), count.end(), 0);
    tr.geometry({gclip.data(), gidx.data(), gidx.size() / 3}, Vec2(0.f), false, false, counters);
    tr.rasterize(sh, counters);
    int bad = 0;
    for (int c : count) bad += c != 1;
    CHECK(bad == 0);
    // And with a jittered pass (vertices no longer on the sample grid).
    std::fill(count.begin(), count.end(), 0);
    tr.geometry({gclip.data(), gidx.data(), gidx.size() / 3}, passJitter(7, 1.f), false, false, counters);
    tr.rasterize(sh, counters);
    int interior = 0, badJ = 0;
    for (int y = 1; y < H - 1; ++y)
      for (int x = 1; x < W - 1; ++x)
        for (int s = 0; s < S; ++s) ++interior, badJ += count[(std::size_t(y) * W + x) * S + s] != 1;
    CHECK(badJ == 0);
    CHECK(interior > 0);
  }
}

namespace {

// Exact area of the unit pixel [x,x+1]x[y,y+1] on the side a*px + b*py + c >= 0 (polygon clipping).
double coveredFraction(int x, int y, double a, double b, double c) {
  std::vector<std::pair<double, double>> poly = {{x, y}, {x + 1.0, y}, {x + 1.0, y + 1.0}, {x, y + 1.0}}, out;
  for (std::size_t i = 0; i < poly.size(); ++i) {
    const auto p = poly[i], q = poly[(i + 1) % poly.size()];
    const double dp = a * p.first + b * p.second + c, dq = a * q.first + b * q.second + c;
    if (dp >= 0) out.push_back(p);
    if ((dp >= 0) != (dq >= 0)) {
      const double t = dp / (dp - dq);
      out.push_back({p.first + t * (q.first - p.first), p.second + t * (q.second - p.second)});
    }
  }
  double area = 0;
  for (std::size_t i = 0; i < out.size(); ++i) {
    const auto p = out[i], q = out[(i + 1) % out.size()];
    area += p.first * q.second - q.first * p.second;
  }
  return std::abs(area) * 0.5;
}

}  // namespace

TEST_CASE("raster_slivers: 4096 needle triangles of a fan share their edges exactly", "[raster][fill]") {
  // Each triangle spans 0.088 degrees: about 0.05 px wide at its far end, 30 px long.
  const int W = 80, H = 80, K = 4096;
  std::vector<Vec4> clip = {ndcOf(40.25, 39.75, W, H)};
  for (int k = 0; k < K; ++k) {
    const double a = 2.0 * M_PI * k / K;
    clip.push_back(ndcOf(40.25 + 33.0 * std::cos(a), 39.75 + 33.0 * std::sin(a), W, H));
  }
  std::vector<std::uint32_t> idx;
  for (std::uint32_t k = 0; k < K; ++k) idx.insert(idx.end(), {0u, 1u + k, 1u + (k + 1) % K});
  for (int msaa : {1, 4}) {
    TileRasterizer tr(W, H, msaa, K);
    tr.setDepthTest(false);
    const int S = tr.samples();
    std::vector<int> count(std::size_t(W) * H * S, 0);
    CountShader sh{&count, W, S};
    Counters counters;
    tr.geometry({clip.data(), idx.data(), std::size_t(K)}, Vec2(0.f), false, false, counters);
    tr.rasterize(sh, counters);
    const SamplePattern pat = tr.pattern();
    int twice = 0, holes = 0;
    for (int y = 0; y < H; ++y)
      for (int x = 0; x < W; ++x)
        for (int s = 0; s < S; ++s) {
          const int c = count[(std::size_t(y) * W + x) * S + s];
          twice += c > 1;
          const double sx = x + 0.5 + pat.dx[s] / 16.0, sy = y + 0.5 + pat.dy[s] / 16.0;
          if (std::hypot(sx - 40.25, sy - 39.75) < 32.9 && c != 1) ++holes;
        }
    CHECK(twice == 0);
    CHECK(holes == 0);
  }
}

TEST_CASE("msaa_edge_coverage: a half-plane edge approaches the exact covered fraction", "[raster][msaa]") {
  const int W = 64, H = 64;
  // Half-plane a x + b y + c >= 0 with an irrational slope, as a huge triangle (guard band).
  const double ang = 0.3 + std::sqrt(2.0) * 0.1, a = std::cos(ang), b = std::sin(ang), c = -(a * 31.3 + b * 33.7);
  // Two points on the line and one far on the covered side.
  const double tx = -b, ty = a;
  const double x0 = 31.3 - 1000 * tx, y0 = 33.7 - 1000 * ty, x1 = 31.3 + 1000 * tx, y1 = 33.7 + 1000 * ty;
  const double x2 = 31.3 + 1000 * a, y2 = 33.7 + 1000 * b;
  std::vector<Vec4> clip = {ndcOf(x0, y0, W, H), ndcOf(x1, y1, W, H), ndcOf(x2, y2, W, H)};
  std::vector<std::uint32_t> idx = {0, 1, 2};
  auto meanError = [&](int msaa, int passes) {
    TileRasterizer tr(W, H, msaa, 1);
    const int S = tr.samples();
    std::vector<double> acc(std::size_t(W) * H, 0.0);
    Counters counters;
    for (int pass = 0; pass < passes; ++pass) {
      std::vector<int> count(std::size_t(W) * H * S, 0);
      CountShader sh{&count, W, S};
      tr.geometry({clip.data(), idx.data(), 1}, passJitter(pass, 1.f), false, false, counters);
      tr.rasterize(sh, counters);
      for (std::size_t p = 0; p < acc.size(); ++p) {
        int n = 0;
        for (int s = 0; s < S; ++s) n += count[p * S + s];
        acc[p] += double(n) / S;
      }
    }
    double err = 0;
    int edge = 0;
    for (int y = 0; y < H; ++y)
      for (int x = 0; x < W; ++x) {
        const double exact = coveredFraction(x, y, a, b, c);
        if (exact > 0 && exact < 1) ++edge;
        err += std::abs(acc[std::size_t(y) * W + x] / passes - exact);
      }
    return err / edge;
  };
  const double e1 = meanError(1, 1), e4 = meanError(4, 1), e16 = meanError(16, 1);
  INFO("mean abs coverage error over edge pixels: 1x " << e1 << ", 4x " << e4 << ", 16x " << e16);
  CHECK(e4 < e1);
  CHECK(e16 < e4);
  CHECK(e16 < 0.06);
  // Progressive jittered passes converge too (box filter): 64 passes of 1x.
  const double e1p = meanError(1, 64), e4p = meanError(4, 16);
  INFO("1x with 64 jittered passes " << e1p << ", 4x with 16 passes " << e4p);
  CHECK(e1p < 0.03);
  CHECK(e4p < 0.03);
}

TEST_CASE("depth_reversed_z: plane pairs 1e-3 z apart keep their order from z = 1 to 1e4", "[raster][depth]") {
  const int W = 64, H = 64;
  for (auto [n, f] : {std::pair{0.01f, 1e4f}, std::pair{1e-3f, 1e5f}}) {
    const Mat4 proj = glm::perspective(glm::radians(60.f), 1.f, n, f);
    for (float z : {1.f, 10.f, 100.f, 1000.f, 1e4f * 0.99f}) {
      if (z * 1.001f >= f) continue;
      // Two slightly tilted quads, the nearer at view depth z, the farther at z (1 + 1e-3); drawn in both
      // orders. Triangles 0,1 are the near quad.
      auto quad = [&](float d, std::vector<Vec4>& v) {
        const float s = d * 2.f;  // wider than the view
        for (int k = 0; k < 4; ++k) {
          const float x = (k & 1) ? s : -s, y = (k & 2) ? s : -s;
          const float zz = -d * (1.f + 2e-4f * (x + y) / s);  // a slight tilt, far less than the gap
          v.push_back(proj * Vec4(x, y, zz, 1.f));
        }
      };
      for (int order = 0; order < 2; ++order) {
        std::vector<Vec4> clip;
        quad(order == 0 ? z : z * 1.001f, clip);
        quad(order == 0 ? z * 1.001f : z, clip);
        std::vector<std::uint32_t> idx = {0, 1, 3, 0, 3, 2, 4, 5, 7, 4, 7, 6};
        TileRasterizer tr(W, H, 1, 4);
        std::vector<int> id(std::size_t(W) * H, -1);
        IdShader sh{&id, nullptr, nullptr, W, 1};
        Counters counters;
        tr.geometry({clip.data(), idx.data(), 4}, Vec2(0.f), true, false, counters);
        tr.rasterize(sh, counters);
        const int nearFirst = order == 0 ? 1 : 0;  // which pair of prims is the near quad
        int wrong = 0;
        for (int v : id) {
          const bool isNear = nearFirst ? (v == 0 || v == 1) : (v == 2 || v == 3);
          wrong += !isNear;
        }
        INFO("near " << n << " far " << f << " z " << z << " order " << order);
        CHECK(wrong == 0);
      }
    }
  }
}

namespace {

struct CastCamera {
  Mat4 view, proj, invVP;
  Vec3 eye;
  CastCamera(Vec3 eye_, Vec3 at, float fovDeg, float aspect, float n, float f) : eye(eye_) {
    view = glm::lookAt(eye_, at, Vec3(0, 1, 0));
    proj = glm::perspective(glm::radians(fovDeg), aspect, n, f);
    invVP = glm::inverse(proj * view);
  }
  // Ray direction through the film position (pixels).
  Vec3 dir(double px, double py, int W, int H) const {
    const Vec4 a = invVP * Vec4(float(2 * px / W - 1), float(1 - 2 * py / H), -1.f, 1.f);
    const Vec4 b = invVP * Vec4(float(2 * px / W - 1), float(1 - 2 * py / H), 1.f, 1.f);
    return glm::normalize(Vec3(b) / b.w - Vec3(a) / a.w);
  }
};

// Ray-triangle (Moller-Trumbore), returns t or -1, and the barycentrics.
double rayTri(const Vec3& o, const Vec3& d, const Vec3& a, const Vec3& b, const Vec3& c, Vec3* bary = nullptr) {
  const glm::dvec3 O(o), D(d), A(a), B(b), C(c);
  const glm::dvec3 e1 = B - A, e2 = C - A, p = glm::cross(D, e2);
  const double det = glm::dot(e1, p);
  if (std::abs(det) < 1e-300) return -1;
  const glm::dvec3 s = O - A;
  const double u = glm::dot(s, p) / det;
  const glm::dvec3 q = glm::cross(s, e1);
  const double v = glm::dot(D, q) / det, t = glm::dot(e2, q) / det;
  if (u < 0 || v < 0 || u + v > 1) return -1;
  if (bary) *bary = Vec3(float(1 - u - v), float(u), float(v));
  return t;
}

}  // namespace

TEST_CASE("clip_behind_camera: vertices behind the eye, w = 0, coordinates 1e5", "[raster][clip]") {
  const int W = 96, H = 64;
  const CastCamera cam(Vec3(0, 0, 0), Vec3(0, 0, -1), 60.f, float(W) / H, 0.01f, 30000.f);
  const Mat4 vp = cam.proj * cam.view;
  struct Case {
    const char* name;
    Vec3 a, b, c;
  };
  const Case cases[] = {
      {"one vertex behind the eye", Vec3(-3, -1, -4), Vec3(3, -1, -4), Vec3(0.5f, -1, 5)},
      {"two vertices behind the eye", Vec3(-2, -1, 3), Vec3(2.5f, -1, 3), Vec3(0.3f, 1, -6)},
      {"a vertex with w = 0", Vec3(-3, -1, -4), Vec3(3, -1.2f, -5), Vec3(1, -1, 0)},
      {"coordinates 1e5", Vec3(-1e5f, -1, -1e5f), Vec3(1e5f, -1, -1e5f), Vec3(0, -1, 1e5f)},
      {"huge, far 3e4 cut", Vec3(-1e5f, -40, -2e4f), Vec3(1e5f, -40, -2e4f), Vec3(0, 3e4f, -4e4f)},
  };
  for (const Case& cs : cases) {
    std::vector<Vec4> clip = {vp * Vec4(cs.a, 1), vp * Vec4(cs.b, 1), vp * Vec4(cs.c, 1)};
    std::vector<std::uint32_t> idx = {0, 1, 2};
    TileRasterizer tr(W, H, 1, 1);
    std::vector<int> id(std::size_t(W) * H, -1);
    std::vector<Vec3> bary(std::size_t(W) * H, Vec3(-1));
    IdShader sh{&id, &bary, nullptr, W, 1};
    Counters counters;
    GeometryInput in{clip.data(), idx.data(), 1};
    in.nearW = 0.01f, in.farW = 30000.f;
    tr.geometry(in, Vec2(0.f), true, false, counters);
    tr.rasterize(sh, counters);
    int mismatch = 0, covered = 0, nan = 0, baryErr = 0;
    for (int y = 0; y < H; ++y)
      for (int x = 0; x < W; ++x) {
        const Vec3 d = cam.dir(x + 0.5, y + 0.5, W, H);
        Vec3 bc;
        const double t = rayTri(cam.eye, d, cs.a, cs.b, cs.c, &bc);
        const double depth = t * -d.z;  // view depth of the hit
        const bool hit = t > 0 && depth > 0.01 && depth < 30000.0;
        const bool got = id[std::size_t(y) * W + x] == 0;
        covered += got;
        const Vec3 b = bary[std::size_t(y) * W + x];
        if (got && !isFinite(b)) ++nan;
        if (hit != got) {
          // Allowed only for pixel centres within a few fixed-point units of an edge of the projected
          // triangle: check that the hit status flips within 0.05 px.
          bool nearEdge = false;
          for (int k = 0; k < 8 && !nearEdge; ++k) {
            const double ox = 0.05 * std::cos(k * M_PI / 4), oy = 0.05 * std::sin(k * M_PI / 4);
            const Vec3 d2 = cam.dir(x + 0.5 + ox, y + 0.5 + oy, W, H);
            const double t2 = rayTri(cam.eye, d2, cs.a, cs.b, cs.c);
            const double dep2 = t2 * -d2.z;
            nearEdge = (t2 > 0 && dep2 > 0.01 && dep2 < 30000.0) != hit;
          }
          if (!nearEdge) {
            ++mismatch;
            if (mismatch < 5)
              WARN(cs.name << " px " << x << "," << y << " hit " << hit << " t " << t << " depth " << depth);
          }
        } else if (got && glm::length(b - bc) > 2e-3f * std::max(1.f, float(depth) / 100.f)) {
          ++baryErr;
        }
      }
    INFO(cs.name << ": covered " << covered << " mismatches " << mismatch << " bary errors " << baryErr);
    CHECK(covered > 0);
    CHECK(mismatch == 0);
    CHECK(nan == 0);
    CHECK(baryErr == 0);
  }
}

TEST_CASE("raster_perspective_uv: a floor at 80 degrees tilt matches a ray cast within 1/255", "[raster][uv]") {
  const int W = 128, H = 96;
  // The view direction is 80 degrees from the floor normal.
  const float tilt = glm::radians(80.f);
  const Vec3 eye(0, 1, 0);
  const CastCamera cam(eye, eye + Vec3(0, -std::cos(tilt), -std::sin(tilt)), 50.f, float(W) / H, 0.01f, 1000.f);
  const Mat4 vp = cam.proj * cam.view;
  // Floor quad in front of the camera: x in [-6, 6], z in [-0.6, -40]; uv = ramp across it.
  const Vec3 P[4] = {{-6, 0, -0.6f}, {6, 0, -0.6f}, {-6, 0, -40}, {6, 0, -40}};
  const Vec2 UV[4] = {{0, 0}, {1, 0}, {0, 1}, {1, 1}};
  std::vector<Vec4> clip;
  for (const Vec3& p : P) clip.push_back(vp * Vec4(p, 1));
  std::vector<std::uint32_t> idx = {0, 1, 3, 0, 3, 2};
  TileRasterizer tr(W, H, 1, 2);
  std::vector<int> id(std::size_t(W) * H, -1);
  std::vector<Vec3> bary(std::size_t(W) * H), affine(std::size_t(W) * H);
  IdShader sh{&id, &bary, &affine, W, 1};
  Counters counters;
  tr.geometry({clip.data(), idx.data(), 2}, Vec2(0.f), true, false, counters);
  tr.rasterize(sh, counters);
  float maxErr = 0.f, maxAffine = 0.f;
  int checked = 0;
  for (int y = 0; y < H; ++y)
    for (int x = 0; x < W; ++x) {
      const int t = id[std::size_t(y) * W + x];
      if (t < 0) continue;
      const Vec3 d = cam.dir(x + 0.5, y + 0.5, W, H);
      if (!(d.y < 0)) continue;
      const Vec3 hit = eye + d * (-eye.y / d.y);
      const Vec2 exact((hit.x + 6) / 12, (hit.z + 0.6f) / -39.4f);
      if (exact.x < 0.01f || exact.x > 0.99f || exact.y < 0.001f || exact.y > 0.99f) continue;  // edges
      const std::uint32_t* tri = &idx[3 * t];
      const Vec3 b = bary[std::size_t(y) * W + x], a = affine[std::size_t(y) * W + x];
      const Vec2 uv = b.x * UV[tri[0]] + b.y * UV[tri[1]] + b.z * UV[tri[2]];
      const Vec2 ua = a.x * UV[tri[0]] + a.y * UV[tri[1]] + a.z * UV[tri[2]];
      maxErr = std::max(maxErr, glm::length(uv - exact));
      maxAffine = std::max(maxAffine, glm::length(ua - exact));
      ++checked;
    }
  INFO("checked " << checked << " max |uv error| " << maxErr << " affine control " << maxAffine);
  CHECK(checked > W * H / 4);
  CHECK(maxErr <= 1.f / 255.f);
  CHECK(maxAffine > 10.f / 255.f);
}

// Hierarchical Z rejects a triangle for a whole 8x8 block when its nearest vertex is not nearer than the
// block's farthest key: it must never reject a triangle that wins a sample. Layers of small triangles
// 1e-4 apart in depth, drawn far / near / between, then a large tilted triangle whose nearest corner
// pokes through the front layer: every sample shows exactly the layer, or the part of the tilted
// triangle, that is nearest (the depth at the pixel centre from the exact plane in double).
TEST_CASE("hierarchical_z_exact: early rejection never drops a winning triangle", "[raster][depth]") {
  const int W = 64, H = 64;
  const Mat4 proj = glm::perspective(glm::radians(60.f), 1.f, 0.1f, 100.f);
  for (int msaa : {1, 4}) {
    std::vector<Vec4> clip;
    std::vector<std::uint32_t> idx;
    // Layer l: a screen-filling grid of 8x8 cells (two triangles each) at view depth d.
    auto layer = [&](float d) {
      const float s = d * std::tan(glm::radians(30.f)) * 1.05f;
      const int N = 8;
      const std::uint32_t base = std::uint32_t(clip.size());
      for (int j = 0; j <= N; ++j)
        for (int i = 0; i <= N; ++i) clip.push_back(proj * Vec4(-s + 2 * s * i / N, -s + 2 * s * j / N, -d, 1.f));
      for (int j = 0; j < N; ++j)
        for (int i = 0; i < N; ++i) {
          const std::uint32_t a = base + j * (N + 1) + i, b = a + 1, c = a + N + 1, e = c + 1;
          idx.insert(idx.end(), {a, b, e, a, e, c});
        }
    };
    layer(2.f);          // prims 0..127: the first, farthest-but-one layer
    layer(2.0004f);      // 128..255: behind it, rejected
    layer(1.9996f);      // 256..383: in front, wins everywhere
    layer(1.9998f);      // 384..511: between, rejected
    // 512: a tilted triangle, one corner at depth 1.9, the others at 2.3 (mostly behind the front layer).
    const Vec4 t0 = proj * Vec4(-0.2f, -0.1f, -1.9f, 1.f), t1 = proj * Vec4(1.5f, -1.2f, -2.3f, 1.f),
               t2 = proj * Vec4(0.3f, 1.4f, -2.3f, 1.f);
    const std::uint32_t tb = std::uint32_t(clip.size());
    clip.insert(clip.end(), {t0, t1, t2});
    idx.insert(idx.end(), {tb, tb + 1, tb + 2});
    const std::size_t nTris = idx.size() / 3;

    TileRasterizer tr(W, H, msaa, nTris);
    const int S = tr.samples();
    std::vector<int> id(std::size_t(W) * H * S, -1);
    IdShader sh{&id, nullptr, nullptr, W, S};
    Counters counters;
    tr.geometry({clip.data(), idx.data(), nTris}, Vec2(0.f), true, false, counters);
    tr.rasterize(sh, counters);

    // The tilted triangle at a sample: screen position and 1/w (linear in screen space), in double.
    struct P {
      double x, y, k;
    };
    auto screen = [&](const Vec4& c) { return P{(c.x / c.w + 1) * 0.5 * W, (1 - c.y / c.w) * 0.5 * H, 1.0 / c.w}; };
    const P a = screen(t0), b = screen(t1), c = screen(t2);
    const double area = (b.x - a.x) * (c.y - a.y) - (b.y - a.y) * (c.x - a.x);
    const SamplePattern pat = SamplePattern::make(msaa);
    const double frontKey = 1.0 / 1.9996;
    int wrong = 0, tiltedWins = 0, checked = 0;
    for (int y = 0; y < H; ++y)
      for (int x = 0; x < W; ++x)
        for (int s = 0; s < S; ++s) {
          const double px = x + 0.5 + pat.dx[s] / 16.0, py = y + 0.5 + pat.dy[s] / 16.0;
          const double w0 = ((b.x - px) * (c.y - py) - (b.y - py) * (c.x - px)) / area;
          const double w1 = ((c.x - px) * (a.y - py) - (c.y - py) * (a.x - px)) / area;
          const double w2 = 1 - w0 - w1;
          const double m = std::min({w0, w1, w2});
          const double k = w0 * a.k + w1 * b.k + w2 * c.k;
          const int got = id[(std::size_t(y) * W + x) * S + s];
          if (std::abs(m) < 1e-3 || std::abs(k / frontKey - 1) < 1e-5) continue;  // on an edge or a tie
          ++checked;
          const bool tilted = m > 0 && k > frontKey;
          tiltedWins += tilted;
          if (tilted ? got != 512 : !(got >= 256 && got < 384)) ++wrong;
        }
    INFO("msaa " << msaa << ": " << wrong << " wrong of " << checked << " samples, tilted wins " << tiltedWins);
    CHECK(checked > W * H * S * 9 / 10);
    CHECK(tiltedWins > 20);
    CHECK(wrong == 0);
  }
}
