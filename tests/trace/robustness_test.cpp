// Self-intersection, degenerate geometry and invalid rays (TESTS.md offset_no_reintersect,
// degenerate_geometry_ok, invalid_ray_filter).
#include <catch2/catch.hpp>

#include <atomic>
#include <bit>
#include <limits>
#include <vector>
#include <cmath>

#include "renderer/core/Rng.h"
#include "renderer/image/Metrics.h"
#include "tests/trace/TraceHarness.h"
#include "renderer/trace/TraceScene.h"
#include "tests/trace/SceneBuilders.h"

using namespace lucent;
using namespace lucent::test;

TEST_CASE("offset_no_reintersect: rays spawned from 1000 random triangle hits never re-hit the source",
          "[trace][robust]") {
  Pcg32 rng(7);
  auto u = [&] { return rng.uniform(); };
  int rehits = 0, tested = 0;
  for (int trial = 0; trial < 1000; ++trial) {
    // A random triangle whose coordinates are of magnitude 10^e, e in [-4, 6].
    const float e = -4.f + 10.f * u();
    const float scale = std::pow(10.f, e);
    const Vec3 c = (Vec3(u(), u(), u()) * 2.f - 1.f) * scale;
    SceneDesc s;
    s.materials.push_back(diffuse(Color(0.5f)));
    ShapeDesc sh;
    for (int k = 0; k < 3; ++k) sh.mesh.positions.push_back(c + (Vec3(u(), u(), u()) * 2.f - 1.f) * scale);
    sh.mesh.indices = {0, 1, 2};
    s.shapes.push_back(sh);
    const TraceScene ts(s);
    if (ts.primitiveCount() == 0) continue;
    // A ray from outside to a random point inside the triangle.
    const Vec3& a = sh.mesh.positions[0];
    const Vec3& b = sh.mesh.positions[1];
    const Vec3& d = sh.mesh.positions[2];
    float b1 = u(), b2 = u();
    if (b1 + b2 > 1) b1 = 1 - b1, b2 = 1 - b2;
    const Vec3 target = a + b1 * (b - a) + b2 * (d - a);
    const Vec3 n = glm::normalize(glm::cross(b - a, d - a));
    Ray r;
    r.o = target + n * (3.f * scale) + Vec3(u() - 0.5f, u() - 0.5f, u() - 0.5f) * scale;
    r.d = glm::normalize(target - r.o);
    const std::optional<Hit> hit = ts.intersect(r);
    if (!hit) continue;
    ++tested;
    // Random directions on both sides (reflection and transmission).
    for (int k = 0; k < 1000; ++k) {
      const float z = 1.f - 2.f * u(), phi = 2.f * kPi * u(), rr = safeSqrt(1.f - z * z);
      const Vec3 dir(rr * std::cos(phi), rr * std::sin(phi), z);
      if (std::fabs(glm::dot(dir, hit->ng)) < 1e-3f) continue;
      if (ts.intersect(spawnRay(*hit, dir))) ++rehits;
    }
  }
  INFO("tested " << tested << " hits");
  CHECK(tested > 900);
  CHECK(rehits == 0);
}

TEST_CASE("spawned rays from a sphere do not re-hit it and refracted rays reach the far side", "[trace][robust]") {
  for (float scale : {1e-3f, 1.f, 1e4f}) {
    SceneDesc s;
    s.materials.push_back(diffuse(Color(0.5f)));
    addSphere(s, Vec3(3.f, -2.f, 1.f) * scale, scale, 0);
    const TraceScene ts(s);
    Pcg32 rng(3);
    int outsideRehits = 0, insideMisses = 0;
    for (int k = 0; k < 2000; ++k) {
      Ray r;
      r.o = Vec3(3.f, -2.f, 1.f) * scale + Vec3(0, 0, 5.f * scale);
      r.d = glm::normalize(Vec3(0.3f * (rng.uniform() - 0.5f), 0.3f * (rng.uniform() - 0.5f), -2.f));
      const auto hit = ts.intersect(r);
      REQUIRE(hit);
      const Vec3 out = glm::normalize(hit->ng + Vec3(rng.uniform() - 0.5f, rng.uniform() - 0.5f, rng.uniform() - 0.5f));
      if (glm::dot(out, hit->ng) > 0.05f && ts.intersect(spawnRay(*hit, out))) ++outsideRehits;
      const auto far = ts.intersect(spawnRay(*hit, r.d));
      if (!far || far->t < 1e-3f * scale) ++insideMisses;
    }
    INFO("scale " << scale);
    CHECK(outsideRehits == 0);
    CHECK(insideMisses == 0);
  }
}

TEST_CASE("degenerate_geometry_ok: degenerate triangles are dropped, counted and never hit", "[trace][robust]") {
  SceneDesc s;
  s.materials.push_back(diffuse(Color(0.5f)));
  ShapeDesc sh;
  const float nan = std::numeric_limits<float>::quiet_NaN(), inf = std::numeric_limits<float>::infinity();
  sh.mesh.positions = {{0, 0, 0}, {1, 0, 0}, {2, 0, 0},                     // collinear
                       {0, 1, 0}, {nan, 1, 0}, {1, 1, 1}, {inf, 0, 0}, {1e30f, 0, 0},
                       {-1, -1, 0}, {1, -1, 0}, {0, 1, 0}};                  // one good triangle
  sh.mesh.indices = {0, 1, 2,  0, 0, 1,  3, 4, 5,  3, 6, 5,  3, 7, 5,  8, 9, 10};
  s.shapes.push_back(sh);
  const TraceScene ts(s);
  CHECK(ts.degeneratePrimitives() == 5);
  CHECK(ts.primitiveCount() == 1);
  Ray r;
  r.o = {0, 0, 5};
  r.d = {0, 0, -1};
  const auto hit = ts.intersect(r);
  REQUIRE(hit);
  CHECK(hit->prim == 5);  // the SceneDesc index, not Embree's compacted one
  CHECK(hit->t == Approx(5.f));
  CHECK(isFinite(hit->p));
}

TEST_CASE("invalid_ray_filter: NaN/Inf rays miss without reaching Embree", "[trace][robust]") {
  SceneDesc s;
  s.materials.push_back(diffuse(Color(0.5f)));
  addQuad(s, {-1, -1, 0}, {2, 0, 0}, {0, 2, 0}, 0);
  const TraceScene ts(s);
  const float nan = std::numeric_limits<float>::quiet_NaN(), inf = std::numeric_limits<float>::infinity();
  Ray good;
  good.o = {0, 0, 1};
  good.d = {0, 0, -1};
  REQUIRE(ts.intersect(good));
  REQUIRE(ts.occluded(good));
  for (int k = 0; k < 5; ++k) {
    Ray r = good;
    if (k == 0) r.o.x = nan;
    if (k == 1) r.d.y = nan;
    if (k == 2) r.tmin = nan;
    if (k == 3) r.d.z = -inf;
    if (k == 4) r.d = Vec3(0.f);
    CHECK_FALSE(ts.intersect(r));
    CHECK_FALSE(ts.occluded(r));
  }
}

TEST_CASE("hit attributes: shading normals and uvs are interpolated, sphere uv is lat/long", "[trace]") {
  SceneDesc s;
  s.materials.push_back(diffuse(Color(0.5f)));
  ShapeDesc sh;
  sh.mesh.positions = {{-1, -1, 0}, {1, -1, 0}, {0, 1, 0}};
  sh.mesh.normals = {{0, 0, 1}, {0, 0, 1}, glm::normalize(Vec3(0, 1, 1))};
  sh.mesh.uvs = {{0, 0}, {1, 0}, {0.5f, 1}};
  sh.mesh.indices = {0, 1, 2};
  s.shapes.push_back(sh);
  addSphere(s, {0, 0, -10}, 2.f, 0);
  const TraceScene ts(s);
  Ray r;
  r.o = {0, 0, 3};
  r.d = {0, 0, -1};
  auto h = ts.intersect(r);
  REQUIRE(h);
  CHECK(h->shape == 0);
  CHECK(h->uv.x == Approx(0.5f));
  CHECK(h->uv.y == Approx(0.5f));
  CHECK(h->ng.z == Approx(1.f));
  CHECK(h->ns.y > 0.1f);
  CHECK(glm::length(h->ns) == Approx(1.f));
  r.o = {0, 5, -10};
  r.d = {0, -1, 0};
  h = ts.intersect(r);
  REQUIRE(h);
  CHECK(h->shape == 1);
  CHECK(h->t == Approx(3.f));
  CHECK(h->uv.y == Approx(0.f).margin(1e-6));  // +y pole
  CHECK(ts.buildSeconds() >= 0.0);
  CHECK(ts.memoryBytes() > 0);
}

TEST_CASE("watertight_far_sphere: rays from inside a closed far-away triangle sphere never escape", "[trace][robust]") {
  // A closed UV sphere (shared vertices, so edges are exactly shared) of radius 2 far from the origin.
  const Vec3 c(148376.f, 1234.f, -223423.f);
  const int nu = 64, nv = 32;
  SceneDesc s;
  s.materials.push_back(diffuse(Color(0.5f)));
  ShapeDesc sh;
  sh.mesh.positions.push_back(c + Vec3(0, 2, 0));
  for (int j = 1; j < nv; ++j)
    for (int i = 0; i < nu; ++i) {
      const float th = kPi * j / nv, ph = 2 * kPi * i / nu;
      sh.mesh.positions.push_back(c + 2.f * Vec3(std::sin(th) * std::cos(ph), std::cos(th), std::sin(th) * std::sin(ph)));
    }
  sh.mesh.positions.push_back(c - Vec3(0, 2, 0));
  auto ring = [&](int j, int i) { return std::uint32_t(1 + (j - 1) * nu + (i % nu)); };
  const std::uint32_t bottom = std::uint32_t(sh.mesh.positions.size() - 1);
  for (int i = 0; i < nu; ++i) {
    sh.mesh.indices.insert(sh.mesh.indices.end(), {0u, ring(1, i + 1), ring(1, i)});
    sh.mesh.indices.insert(sh.mesh.indices.end(), {bottom, ring(nv - 1, i), ring(nv - 1, i + 1)});
    for (int j = 1; j < nv - 1; ++j) {
      sh.mesh.indices.insert(sh.mesh.indices.end(), {ring(j, i), ring(j, i + 1), ring(j + 1, i + 1)});
      sh.mesh.indices.insert(sh.mesh.indices.end(), {ring(j, i), ring(j + 1, i + 1), ring(j + 1, i)});
    }
  }
  s.shapes.push_back(sh);
  const TraceScene ts(s);
  REQUIRE(ts.degeneratePrimitives() == 0);
  Pcg32 rng(5);
  const int n = 200000;
  int misses = 0;
  for (int k = 0; k < n; ++k) {
    Ray r;
    r.o = c + Vec3(rng.uniform() - 0.5f, rng.uniform() - 0.5f, rng.uniform() - 0.5f);
    // Aim at vertices half of the time: the hardest case for a non-watertight test.
    const Vec3 target = (k & 1) ? sh.mesh.positions[rng.next() % sh.mesh.positions.size()]
                                : c + 2.f * glm::normalize(Vec3(rng.uniform() - 0.5f, rng.uniform() - 0.5f, rng.uniform() - 0.5f));
    r.d = glm::normalize(target - r.o);
    if (!ts.intersect(r)) ++misses;
  }
  INFO("misses " << misses << " of " << n);
  CHECK(double(misses) / n <= 2e-5);
}

namespace {
// Fault injection at the kernel boundary: the scene inputs are sanitised (a NaN albedo makes a black
// BSDF, a NaN light has no power), so NaNs are injected into 0.1% of the path tracer's samples instead.
struct NanInjector {
  const PathTracer& inner;
  mutable std::atomic<std::uint64_t> injected{0};
  Color Li(const Ray& ray, Sampler& sampler, Counters& counters) const {
    Color L = inner.Li(ray, sampler, counters);
    if (sampler.get1D() < 0.001f) {
      injected.fetch_add(1);
      L.y = (sampler.get1D() < 0.5f) ? std::numeric_limits<float>::quiet_NaN() : std::numeric_limits<float>::infinity();
    }
    return L;
  }
};
}  // namespace

TEST_CASE("nan_sample_guard: non-finite samples are dropped and counted, never written", "[trace][robust]") {
  const SceneDesc s = cornellBox(32, 32, 64);
  const Plan plan = fullPlan();
  const Camera camera(s.camera, 32, 32);
  const MaterialSet materials(s);
  const LightSet lights(s);
  const TraceScene geometry(s);
  const TraceContext ctx{s, geometry, materials, lights, plan, camera};
  const PathTracer pt(ctx);
  const NanInjector k{pt};
  Film film(32, 32);
  Counters counters;
  StopToken stop;
  parallelTiles(32, 32, 2, stop, counters, [&](const Tile& t, Counters& c) { renderTile(k, ctx, t, 0, 64, film, c); });
  const Image img = film.resolve();
  INFO("injected " << k.injected.load());
  CHECK(k.injected.load() > 20);
  CHECK(counters[Counters::nan_samples] == k.injected.load());
  CHECK(countNonFinite(img) == 0);
  std::uint64_t written = 0;
  for (int y = 0; y < 32; ++y)
    for (int x = 0; x < 32; ++x) written += film.pixel(x, y).n;
  CHECK(written + k.injected.load() == counters[Counters::samples]);
}

TEST_CASE("nextFloatUp/Down equal std::nextafter towards +-infinity, bit for bit", "[trace][robust]") {
  std::vector<float> values = {0.f, -0.f, 1.f, -1.f, kInfinity, -kInfinity, std::numeric_limits<float>::max(),
                               -std::numeric_limits<float>::max(), std::numeric_limits<float>::min(),
                               -std::numeric_limits<float>::min(), std::numeric_limits<float>::denorm_min(),
                               -std::numeric_limits<float>::denorm_min()};
  Pcg32 rng(11);
  for (int i = 0; i < 100000; ++i) values.push_back(std::bit_cast<float>(rng.next()));  // every exponent
  int compared = 0;
  for (float v : values) {
    if (std::isnan(v)) {
      CHECK(std::isnan(nextFloatUp(v)));
      CHECK(std::isnan(nextFloatDown(v)));
      continue;
    }
    REQUIRE(std::bit_cast<std::uint32_t>(nextFloatUp(v)) == std::bit_cast<std::uint32_t>(std::nextafter(v, kInfinity)));
    REQUIRE(std::bit_cast<std::uint32_t>(nextFloatDown(v)) ==
            std::bit_cast<std::uint32_t>(std::nextafter(v, -kInfinity)));
    ++compared;
  }
  CHECK(compared > 99000);
}

// Camera rays go through TraceScene::intersectPacket (16 lanes) and the tile loop groups them in
// whatever packs the tile and the pass size give; the image is only independent of that grouping if a
// lane's answer depends on its own ray alone. Also: invalid rays in a packet miss without disturbing
// the valid lanes, and a packet agrees with intersect() on what was hit.
TEST_CASE("packet_lanes_independent: a lane's hit does not depend on the other lanes or the packet size",
          "[trace][robust][packet]") {
  SceneDesc s = cornellBox(64, 64, 1);
  addSphere(s, Vec3(-0.4f, 0.4f, 0.f), 0.3f, 0);  // a user-geometry lane too (sphere)
  const TraceScene ts(s);
  Pcg32 rng(11);
  auto u = [&] { return rng.uniform(); };
  std::vector<Ray> rays(16 * 40);
  for (std::size_t i = 0; i < rays.size(); ++i) {
    Ray& r = rays[i];
    r.o = Vec3(0.f, 1.f, 3.9f) + Vec3(u() - 0.5f, u() - 0.5f, 0.f) * 0.02f;
    r.d = glm::normalize(Vec3(2.2f * (u() - 0.5f), 1.f + 2.2f * (u() - 0.5f), 0.f) - r.o);
    r.tmin = 0.f;
    r.tmax = kInfinity;
    if (i % 37 == 5) r.d = Vec3(std::numeric_limits<float>::quiet_NaN());  // filtered: must miss
    if (i % 41 == 7) r.d = glm::normalize(Vec3(0.f, 0.f, 1.f));                // away from the box: misses
  }
  auto same = [](const std::optional<Hit>& a, const std::optional<Hit>& b) {
    if (a.has_value() != b.has_value()) return false;
    if (!a) return true;
    return std::bit_cast<std::uint32_t>(a->t) == std::bit_cast<std::uint32_t>(b->t) && a->shape == b->shape &&
           a->prim == b->prim && a->p == b->p && a->ng == b->ng && a->uv == b->uv;
  };
  int hits = 0, mismatchAlone = 0, mismatchShifted = 0, disagree = 0, invalidHit = 0;
  for (std::size_t base = 0; base + 16 <= rays.size(); base += 16) {
    std::optional<Hit> full[16];
    ts.intersectPacket(&rays[base], 16, full);
    for (int i = 0; i < 16; ++i) {
      std::optional<Hit> alone[1];
      ts.intersectPacket(&rays[base + i], 1, alone);
      if (!same(full[i], alone[0])) ++mismatchAlone;
      // The same ray in another lane of a packet of other rays.
      Ray mixed[16];
      for (int k = 0; k < 16; ++k) mixed[k] = rays[(base + 16 + k * 7) % rays.size()];
      mixed[(i + 5) % 16] = rays[base + i];
      std::optional<Hit> shifted[16];
      ts.intersectPacket(mixed, 16, shifted);
      if (!same(full[i], shifted[(i + 5) % 16])) ++mismatchShifted;
      const std::optional<Hit> single = ts.intersect(rays[base + i]);
      if (single.has_value() != full[i].has_value() || (single && single->shape != full[i]->shape)) ++disagree;
      if (full[i] && !isFinite(rays[base + i].d)) ++invalidHit;
      hits += full[i].has_value();
    }
  }
  INFO(hits << " of " << rays.size() << " rays hit");
  CHECK(hits > int(rays.size()) / 2);
  CHECK(mismatchAlone == 0);
  CHECK(mismatchShifted == 0);
  CHECK(disagree == 0);
  CHECK(invalidHit == 0);
}

// The path tracer traces its paths in packets (PathTracer::LiPacket) and their bounce and shadow rays
// through TraceScene's packet queries, whose width follows the CPU (16 lanes with AVX-512, 8 with AVX2).
// A path must stay a pure function of its own camera ray and sampler, or split jobs would not merge
// exactly and images would depend on the packet width: every width, and a path traced alone, give the
// same radiance bit for bit (glass and mirror spheres for specular and user-geometry lanes).
TEST_CASE("path_packets_pure: a path's radiance does not depend on its packet or the packet width",
          "[trace][robust][packet]") {
  SceneDesc s = cornellBox(24, 24, 8);
  addSphere(s, Vec3(-0.4f, -0.6f, 0.2f), 0.3f, addMaterial(s, mirror(Color(0.9f))));
  MaterialDesc glass;
  glass.type = MaterialType::Dielectric;
  glass.ior = 1.5f;
  addSphere(s, Vec3(0.45f, -0.55f, -0.1f), 0.35f, addMaterial(s, glass));
  s.render.max_depth = 12;
  const Plan plan = fullPlan();
  const Camera camera(s.camera, 24, 24);
  const MaterialSet materials(s);
  const LightSet lights(s);
  auto render = [&](int width) {
    TraceScene::forcePacketWidth(width);
    const TraceScene geometry(s);
    TraceScene::forcePacketWidth(0);
    CHECK(geometry.packetWidth() == (width ? width : geometry.packetWidth()));
    const TraceContext ctx{s, geometry, materials, lights, plan, camera};
    const PathTracer pt(ctx);
    Film film(24, 24);
    Counters counters;
    StopToken stop;
    parallelTiles(24, 24, 2, stop, counters, [&](const Tile& t, Counters& c) { renderTile(pt, ctx, t, 0, 8, film, c); });
    // Paths one at a time against the same paths in one packet, for the pixels of one row.
    int alone = 0, mismatched = 0;
    for (int x = 0; x < 24; ++x) {
      Sampler samplers[PathTracer::kPacket], single[PathTracer::kPacket];
      Ray rays[PathTracer::kPacket];
      for (int i = 0; i < PathTracer::kPacket; ++i) {
        samplers[i] = Sampler(s.render.sampler, s.render.seed);
        samplers[i].start(x, 12, std::uint64_t(i));
        const Vec2 j = samplers[i].getFirst2D();
        rays[i] = camera.generateRay(float(x) + j.x, 12.f + j.y);
        single[i] = samplers[i];
      }
      Color packet[PathTracer::kPacket];
      pt.LiPacket(rays, samplers, PathTracer::kPacket, packet, counters);
      for (int i = 0; i < PathTracer::kPacket; ++i) {
        const Color one = pt.Li(rays[i], single[i], counters);
        ++alone;
        if (std::bit_cast<std::uint32_t>(one.x) != std::bit_cast<std::uint32_t>(packet[i].x) ||
            std::bit_cast<std::uint32_t>(one.y) != std::bit_cast<std::uint32_t>(packet[i].y) ||
            std::bit_cast<std::uint32_t>(one.z) != std::bit_cast<std::uint32_t>(packet[i].z))
          ++mismatched;
      }
    }
    CHECK(alone == 24 * PathTracer::kPacket);
    CHECK(mismatched == 0);
    CHECK(counters[Counters::specular_events] > 0);
    CHECK(counters[Counters::refraction_events] > 0);
    return film.resolve();
  };
  const Image native = render(0);
  for (int width : {1, 4, 8, 16}) {
    INFO("packet width " << width);
    const Image img = render(width);
    REQUIRE(img.rgb.size() == native.rgb.size());
    int differing = 0;
    for (std::size_t i = 0; i < img.rgb.size(); ++i)
      differing += std::bit_cast<std::uint32_t>(img.rgb[i]) != std::bit_cast<std::uint32_t>(native.rgb[i]);
    CHECK(differing == 0);
  }
}
