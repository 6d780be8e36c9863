// Adaptive sampling (render.adaptive): the test of one pixel (Cycles' error, x5 threshold), the test
// points (every 16 samples from min_spp), the 3x3 dilation, converged pixels taking no samples, thread
// and pass-cut independence, and an image mean unbiased against uniform sampling.
#include <catch2/catch.hpp>

#include <cmath>
#include <cstring>

#include "renderer/render/AdaptiveSampling.h"
#include "renderer/render/Render.h"
#include "tests/trace/SceneBuilders.h"

using namespace lucent;

namespace {

// A diffuse floor under a small area light in the lower part of the frame, a constant sky above: the sky's
// pixels (camera rays that escape) have no noise at all and converge at the first test, the floor's do not.
SceneDesc skyAndFloor(int res, int spp, double threshold) {
  SceneDesc s;
  s.film = {res, res};
  s.camera.position = {0, 1.5f, 4.f};
  s.camera.look_at = {0, 0.6f, 0};
  s.camera.fov_y = 45.f;
  s.render.spp = spp;
  s.render.max_depth = 4;
  s.render.seed = 3;
  s.render.adaptive = AdaptiveSettings{threshold, 0};
  const int floor = test::addMaterial(s, test::diffuse({0.6f, 0.6f, 0.6f}));
  const int lamp = test::addMaterial(s, test::diffuse({0, 0, 0}, {40.f, 40.f, 40.f}));
  test::addQuad(s, {-3, 0, 3}, {6, 0, 0}, {0, 0, -6}, floor);
  test::addSphere(s, {0.8f, 1.6f, 0.2f}, 0.08f, lamp);
  LightDesc env;
  env.type = LightType::Environment;
  env.radiance = Color(0.3f, 0.35f, 0.4f);
  s.lights.push_back(env);
  return s;
}

// A 1 x 1 film's pixel whose samples 0..7 are c1 and 8..15 are c2: prefix [0, 8), live octave [8, 16).
Film twoHalves(Color c1, Color c2) {
  Film f(1, 1);
  for (std::uint64_t i = 0; i < 16; ++i) f.addSample(0, 0, i < 8 ? c1 : c2, i);
  return f;
}

}  // namespace

TEST_CASE("adaptive: automatic min_spp as Cycles derives it, and the test points", "[render][adaptive]") {
  CHECK(AdaptiveSampling::automaticMinSpp(0.1) == 32);
  CHECK(AdaptiveSampling::automaticMinSpp(0.01) == 64);
  CHECK(AdaptiveSampling::automaticMinSpp(0.001) == 128);
  CHECK(AdaptiveSampling::automaticMinSpp(10) == 9);  // 16 / 10^0.3 = 8.02
  const AdaptiveSampling a(AdaptiveSettings{0.01, 0});
  CHECK(a.minSpp() == 64);
  CHECK(a.firstCheck() == 64);
  CHECK(!a.isCheck(48));
  CHECK(a.isCheck(64));
  CHECK(!a.isCheck(65));
  CHECK(!a.isCheck(72));
  CHECK(a.isCheck(80));
  CHECK(a.nextCheck(0) == 64);
  CHECK(a.nextCheck(64) == 80);
  CHECK(a.nextCheck(79) == 80);
  // A given min_spp rounds up to the next multiple of 16 (and 16 at least).
  CHECK(AdaptiveSampling(AdaptiveSettings{0.01, 50}).firstCheck() == 64);
  CHECK(AdaptiveSampling(AdaptiveSettings{0.01, 1}).firstCheck() == 16);
}

TEST_CASE("adaptive: the pixel error is Cycles' |I - A| over RGB, normalised by sqrt(L) or L, tested at 5x",
          "[render][adaptive]") {
  // Equal halves (8 and 8): |I - A| = |c1 - c2| / 2 per channel. Bright (L = 1.5 >= 1): divided by L.
  const float d = 0.02f;
  Film bright = twoHalves(Color(0.5f - d), Color(0.5f + d));
  const double eBright = 3.0 * d / (1e-4 + 1.5);
  AdaptiveSampling at01(AdaptiveSettings{0.01, 16});
  CHECK(at01.pixelError(bright, 0, 0) == Approx(eBright).epsilon(1e-5));
  // e = 0.04: passes under 5 x 0.01 = 0.05, fails under 5 x 0.0075 = 0.0375 (and the unscaled 0.01).
  CHECK(at01.pixelPasses(bright, 0, 0));
  CHECK(!AdaptiveSampling(AdaptiveSettings{0.0075, 16}).pixelPasses(bright, 0, 0));
  // Dark (L = 0.3 < 1): divided by sqrt(L).
  Film dark = twoHalves(Color(0.1f - d), Color(0.1f + d));
  CHECK(at01.pixelError(dark, 0, 0) == Approx(3.0 * d / (1e-4 + std::sqrt(0.3))).epsilon(1e-5));
  // Unequal halves: the difference scaled by sqrt(n1 n2) / n. Samples 0..15 of c1, 16..19 of c2: prefix
  // [0, 16) and 4 samples of octave [16, 32).
  Film f(1, 1);
  for (std::uint64_t i = 0; i < 20; ++i) f.addSample(0, 0, i < 16 ? Color(0.4f) : Color(0.6f), i);
  const double L = 3 * (16 * 0.4 + 4 * 0.6) / 20.0;  // 1.32: divided by L
  CHECK(at01.pixelError(f, 0, 0) == Approx(3 * 0.2 * std::sqrt(16.0 * 4.0) / 20.0 / (1e-4 + L)).epsilon(1e-5));
  // No halves yet (only sample 0, or a range film without the samples before it): never passes.
  Film one(1, 1);
  one.addSample(0, 0, Color(0.5f), 0);
  CHECK(!std::isfinite(at01.pixelError(one, 0, 0)));
  CHECK(!at01.pixelPasses(one, 0, 0));
}

TEST_CASE("adaptive: the failing pixels are dilated 3x3 - converged stays converged", "[render][adaptive]") {
  // A 6 x 5 film at 16 samples where every pixel passes (constant) except (3, 2) and the corner (0, 4).
  Film f(6, 5);
  for (int y = 0; y < 5; ++y)
    for (int x = 0; x < 6; ++x) {
      const bool noisy = (x == 3 && y == 2) || (x == 0 && y == 4);
      for (std::uint64_t i = 0; i < 16; ++i) f.addSample(x, y, Color(noisy && i >= 8 ? 0.9f : 0.5f), i);
    }
  AdaptiveSampling a(AdaptiveSettings{0.01, 16});
  CHECK(a.apply(f, 16) == 30 - 9 - 4);
  for (int y = 0; y < 5; ++y)
    for (int x = 0; x < 6; ++x) {
      const bool nearCentre = std::abs(x - 3) <= 1 && std::abs(y - 2) <= 1;
      const bool nearCorner = x <= 1 && y >= 3;
      CAPTURE(x, y);
      CHECK(f.converged(x, y) == !(nearCentre || nearCorner));
    }
  CHECK(f.checkedAt() == 16);
  CHECK(a.apply(f, 16) == 0);  // once per sample count
  CHECK(f.convergedPixels() == 17);

  // A tile of a split frame: the pixels beyond its border come from `outside`. The same 6 x 5 block as
  // frame pixels [10, 16) x [20, 25) of a 40 x 40 frame, every pixel of it passing, one failing pixel
  // just left of it at (9, 22): the tile's column 0, rows 1..3 stay.
  Film tile(6, 5);
  for (int y = 0; y < 5; ++y)
    for (int x = 0; x < 6; ++x)
      for (std::uint64_t i = 0; i < 16; ++i) tile.addSample(x, y, Color(0.5f), i);
  int asked = 0;
  const AdaptiveSampling::Outside outside = [&](int fx, int fy) {
    ++asked;
    CHECK(((fx == 9 || fx == 16) && fy >= 19 && fy <= 25));
    return !(fx == 9 && fy == 22);
  };
  const AdaptiveSampling::Outside ring = [&](int fx, int fy) {
    if (fx >= 10 && fx < 16 && (fy == 19 || fy == 25)) return true;
    return outside(fx, fy);
  };
  CHECK(a.apply(tile, 16, 10, 20, 40, 40, &ring) == 27);
  for (int y = 0; y < 5; ++y) CHECK(tile.converged(0, y) == !(y >= 1 && y <= 3));
  CHECK(asked == 14);
  // Without its neighbours' results a tile cannot be tested.
  Film lone(6, 5);
  CHECK_THROWS(a.apply(lone, 16, 10, 20, 40, 40, nullptr));
}

TEST_CASE("adaptive: border results pack a tile's perimeter, read back bit by bit", "[render][adaptive]") {
  Film f(5, 4);
  for (int y = 0; y < 4; ++y)
    for (int x = 0; x < 5; ++x)
      for (std::uint64_t i = 0; i < 16; ++i)
        f.addSample(x, y, Color((x + y) % 2 == 0 && i >= 8 ? 0.9f : 0.5f), i);
  const AdaptiveSampling a(AdaptiveSettings{0.01, 16});
  const std::string bits = a.borderResults(f);
  CHECK(bits.size() == (2 * 5 + 2 * 4 + 7) / 8);
  for (int y = 0; y < 4; ++y)
    for (int x = 0; x < 5; ++x) {
      if (x != 0 && x != 4 && y != 0 && y != 3) {
        CHECK_THROWS(AdaptiveSampling::borderBit(bits, 5, 4, x, y));
        continue;
      }
      CHECK(AdaptiveSampling::borderBit(bits, 5, 4, x, y) == ((x + y) % 2 != 0));
    }
}

TEST_CASE("adaptive: tests at every 16 samples from min_spp - converged pixels take no camera ray",
          "[render][adaptive][counters]") {
  auto scene = std::make_shared<SceneDesc>(skyAndFloor(32, 160, 0.002));
  scene->render.adaptive->min_spp = 32;
  RenderSession session(scene);
  const std::size_t pixels = 32 * 32;
  StopToken stop;
  Counters c;
  // Before min_spp nothing converges, whatever the passes.
  REQUIRE(session.renderSamples(0, 20, stop, c));
  REQUIRE(session.renderSamples(20, 11, stop, c));
  CHECK(session.film().convergedPixels() == 0);
  CHECK(session.film().checkedAt() == 0);
  REQUIRE(session.renderSamples(31, 1, stop, c));  // reaches 32: the first test
  CHECK(session.film().checkedAt() == 32);
  const std::uint64_t atFirst = session.film().convergedPixels();
  CHECK(atFirst > pixels / 4);  // the sky
  CHECK(atFirst < pixels);      // not the lit floor
  CHECK(c[Counters::camera_rays] == 32 * pixels);

  // The next 40 samples take exactly one camera ray per sample of each pixel not converged at the test
  // before the sample: the test at 48 is inside this range, the one at 64 too.
  std::vector<std::uint32_t> before(pixels);
  for (int y = 0; y < 32; ++y)
    for (int x = 0; x < 32; ++x) before[std::size_t(y) * 32 + x] = std::uint32_t(session.film().pixel(x, y).n);
  Counters c2;
  REQUIRE(session.renderSamples(32, 40, stop, c2));
  CHECK(session.film().checkedAt() == 64);
  std::uint64_t taken = 0;
  for (int y = 0; y < 32; ++y)
    for (int x = 0; x < 32; ++x) {
      const std::uint64_t n = session.film().pixel(x, y).n;
      taken += n - before[std::size_t(y) * 32 + x];
      if (before[std::size_t(y) * 32 + x] == 32 && session.film().converged(x, y)) {
        // Converged at 32 (no sample since), 48 or 64: a pixel stops only at a test point.
        CAPTURE(x, y, n);
        CHECK((n == 32 || n == 48 || n == 64));
      }
      if (!session.film().converged(x, y)) CHECK(n == 72);
    }
  CHECK(c2[Counters::camera_rays] == taken);
  CHECK(c2[Counters::samples] == taken);
  CHECK(c2[Counters::camera_rays] < 40 * (pixels - atFirst));
  CHECK(c2[Counters::nan_samples] == 0);

  // A converged pixel's sums do not change any more.
  int cx = -1, cy = -1;
  for (int y = 0; y < 32 && cx < 0; ++y)
    for (int x = 0; x < 32; ++x)
      if (session.film().converged(x, y)) {
        cx = x, cy = y;
        break;
      }
  REQUIRE(cx >= 0);
  const Film::Pixel p0 = session.film().pixel(cx, cy);
  REQUIRE(session.renderSamples(72, 24, stop, c2));
  const Film::Pixel p1 = session.film().pixel(cx, cy);
  CHECK(p1.n == p0.n);
  CHECK(std::memcmp(&p1.sum, &p0.sum, sizeof p0.sum) == 0);
}

TEST_CASE("adaptive: the same film with 1 and 2 threads and however the passes are cut", "[render][adaptive][determinism]") {
  auto one = std::make_shared<SceneDesc>(skyAndFloor(40, 112, 0.02));
  one->render.threads = 1;
  auto two = std::make_shared<SceneDesc>(*one);
  two->render.threads = 2;
  RenderSession a(one), b(two);
  StopToken stop;
  const RenderReport ra = render(a, {}, stop);
  Counters c;
  for (std::uint64_t at = 0; at < 112;) {  // passes of 1, 2, ..., 15 samples: across every test point
    const std::uint32_t n = std::uint32_t(std::min<std::uint64_t>(at % 15 + 1, 112 - at));
    REQUIRE(b.renderSamples(at, n, stop, c));
    at += n;
  }
  CHECK(ra.spp == 112);
  CHECK(a.film().convergedPixels() > 0);
  CHECK(a.film().serialize() == b.film().serialize());
  CHECK(ra.counters[Counters::camera_rays] == c[Counters::camera_rays]);
  REQUIRE(ra.adaptive);
  CHECK(ra.adaptive->stats.mean_spp < 112);
  CHECK(ra.adaptive->stats.mean_spp == Approx(double(a.film().totalSamples()) / (40 * 40)));
  CHECK(ra.adaptive->stats.converged == Approx(double(a.film().convergedPixels()) / (40 * 40)));
  REQUIRE(!ra.passes.empty());
  CHECK(ra.passes.back().adaptive);
}

TEST_CASE("adaptive: every pixel converged stops the job early with stop reason converged", "[render][adaptive][stop]") {
  // A sky-only frame: nothing to sample after the first test.
  auto s = std::make_shared<SceneDesc>(skyAndFloor(16, 4096, 0.01));
  s->camera.look_at = {0, 3, 0};
  s->camera.position = {0, 3, 4};
  s->shapes.clear();
  RenderSession session(s);
  StopToken stop;
  const RenderReport r = render(session, {}, stop);
  CHECK(r.stop_reason == "converged");
  CHECK(r.spp == 64);
  CHECK(r.progress == 1.0);
  REQUIRE(r.adaptive);
  CHECK(r.adaptive->stats.converged == 1.0);
  CHECK(r.adaptive->stats.mean_spp == 64.0);
  CHECK(session.film().errorEstimate() == 0.0);
}

TEST_CASE("adaptive: the image mean is unbiased against uniform sampling (t-test over seeds)",
          "[render][adaptive][statistics]") {
  // K renders of each with their own seeds: the spread of the K image means is an honest measure of
  // their noise whatever the sampler's stratification (a per-pixel s^2 / n is not, for Sobol samples).
  constexpr int kRenders = 6;
  const auto imageMean = [](const Film& f) {
    double sum = 0;
    for (int y = 0; y < f.height(); ++y)
      for (int x = 0; x < f.width(); ++x) {
        const Color m = f.mean(x, y);
        sum += double(m.x) + double(m.y) + double(m.z);
      }
    return sum / (3.0 * f.width() * f.height());
  };
  double ma[kRenders], mu[kRenders], meanSpp = 0;
  for (int k = 0; k < kRenders; ++k) {
    auto adaptive = std::make_shared<SceneDesc>(skyAndFloor(32, 512, 0.003));
    adaptive->render.seed = std::uint64_t(k);
    auto uniform = std::make_shared<SceneDesc>(*adaptive);
    uniform->render.adaptive.reset();
    uniform->render.spp = 128;
    uniform->render.seed = std::uint64_t(100 + k);
    RenderSession a(adaptive), u(uniform);
    StopToken stop;
    render(a, {}, stop);
    render(u, {}, stop);
    ma[k] = imageMean(a.film());
    mu[k] = imageMean(u.film());
    meanSpp += adaptiveStats(a.film()).mean_spp / kRenders;
  }
  const auto meanVar = [](const double* v, double& var) {
    double m = 0;
    for (int k = 0; k < kRenders; ++k) m += v[k] / kRenders;
    var = 0;
    for (int k = 0; k < kRenders; ++k) var += (v[k] - m) * (v[k] - m) / (kRenders - 1);
    return m;
  };
  double va = 0, vu = 0;
  const double a = meanVar(ma, va), u = meanVar(mu, vu);
  const double t = (a - u) / std::sqrt(va / kRenders + vu / kRenders);  // Welch, ~10 degrees of freedom
  CAPTURE(a, u, t, meanSpp);
  CHECK(std::fabs(t) < 4.5);  // two-sided p ~ 0.001
  CHECK(std::fabs(a - u) < 0.01 * u);
  CHECK(meanSpp < 0.5 * 512);  // it did adapt
  CHECK(meanSpp > 96);         // and not all at the first test (min_spp 92, tested from 96)
}
