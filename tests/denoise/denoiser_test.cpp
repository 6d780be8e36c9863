// The denoisers (renderer/denoise, issue 29) on films whose truth is known: a textured, smoothly lit
// plane sampled with Gaussian noise, its albedo and normal exact per sample.
#include <catch2/catch.hpp>

#include <cmath>
#include <limits>

#include "renderer/core/Rng.h"
#include "renderer/denoise/Denoiser.h"
#include "renderer/image/Film.h"

using namespace lucent;

namespace {

constexpr int kSize = 64;

// The true image: a checker albedo (8-pixel squares, 0.2 / 0.8; a thin bright line of 1-pixel width
// at x = 40) under light that falls off smoothly from the left.
Color albedoAt(int x, int y) {
  if (x == 40) return Color(0.95f, 0.9f, 0.85f);
  return ((x / 8 + y / 8) & 1) ? Color(0.8f, 0.7f, 0.6f) : Color(0.2f, 0.25f, 0.3f);
}
float lightAt(int x, int y) { return 1.5f - float(x) / kSize + 0.2f * float(y) / kSize; }
Color truthAt(int x, int y) { return albedoAt(x, y) * lightAt(x, y); }

// spp samples a pixel of the truth times (1 + sigma n), n standard normal (noise proportional to the
// light, as a path tracer's is to the irradiance), with exact features.
Film noisyFilm(int spp, float sigma, std::uint64_t seed) {
  Film film(kSize, kSize);
  film.keepSampleVariance();
  film.keepFeatures();
  for (int y = 0; y < kSize; ++y)
    for (int x = 0; x < kSize; ++x) {
      Pcg32 rng(hashValues(seed, std::uint64_t(x), std::uint64_t(y)));
      FeatureSample f;
      f.albedo = albedoAt(x, y);
      f.normal = Vec3(0.f, 0.f, 1.f);
      f.depth = 5.f;
      for (int i = 0; i < spp; ++i) {
        const double u1 = 1.0 - double(rng.uniform()), u2 = double(rng.uniform());
        const float n = float(std::sqrt(-2.0 * std::log(u1)) * std::cos(6.283185307179586 * u2));
        film.addSample(x, y, truthAt(x, y) * std::max(0.f, 1.f + sigma * n), std::uint64_t(i), f);
      }
    }
  return film;
}

// CONTRACT §4's relative measure against the truth, over the pixels where `where` holds.
template <typename Where>
double error(const Image& img, const Where& where) {
  double acc = 0;
  int n = 0;
  for (int y = 0; y < kSize; ++y)
    for (int x = 0; x < kSize; ++x) {
      if (!where(x, y)) continue;
      const Color t = truthAt(x, y), v = img.at(x, y);
      for (int c = 0; c < 3; ++c) acc += double(v[c] - t[c]) * double(v[c] - t[c]) / (double(t[c]) * t[c] + 0.01);
      n += 3;
    }
  return std::sqrt(acc / n);
}
double error(const Image& img) {
  return error(img, [](int, int) { return true; });
}

}  // namespace

TEST_CASE("NFOR removes most of the noise and keeps the texture the albedo explains", "[denoise]") {
  const Film film = noisyFilm(16, 0.6f, 1);
  const Image raw = film.resolve();
  Denoiser dn(2);
  Image out;
  const double estimate = dn.denoise(film, out);
  REQUIRE(out.width == kSize);
  const double eRaw = error(raw), eOut = error(out);
  CHECK(eOut < 0.35 * eRaw);
  // The checker's edges, and the 1-pixel line, stay: on those pixels too the result beats the input.
  const auto edges = [](int x, int y) { return x % 8 == 0 || x % 8 == 7 || y % 8 == 0 || y % 8 == 7 || x == 40; };
  CHECK(error(out, edges) < 0.6 * error(raw, edges));
  const auto line = [](int x, int) { return x == 40; };
  CHECK(error(out, line) < error(raw, line));
  // Its own error estimate is honest to a factor of 2.
  CHECK(estimate > 0.5 * eOut);
  CHECK(estimate < 2.0 * eOut);
  // No bias: the mean is the input's (which the clipping of 1 + sigma n at 0 lifts above the truth's).
  double mOut = 0, mRaw = 0;
  for (int y = 0; y < kSize; ++y)
    for (int x = 0; x < kSize; ++x) mOut += out.at(x, y).y, mRaw += raw.at(x, y).y;
  CHECK(mOut == Approx(mRaw).epsilon(0.005));
}

TEST_CASE("the preview filter denoises, with an honest estimate, at a fraction of NFOR's work", "[denoise]") {
  const Film film = noisyFilm(16, 0.6f, 2);
  Denoiser dn(2);
  Image out;
  const double estimate = dn.preview(film, out);
  const double eRaw = error(film.resolve()), eOut = error(out);
  CHECK(eOut < 0.6 * eRaw);
  CHECK(estimate > 0.5 * eOut);
  CHECK(estimate < 2.0 * eOut);
}

TEST_CASE("denoising does not depend on the thread count", "[denoise]") {
  const Film film = noisyFilm(8, 0.5f, 3);
  Image one, two, p1, p2;
  Denoiser a(1), b(2);
  a.denoise(film, one);
  b.denoise(film, two);
  CHECK(one.rgb == two.rgb);
  a.preview(film, p1);
  b.preview(film, p2);
  CHECK(p1.rgb == p2.rgb);
  // Buffers are reused: a second run on the same film gives the same image.
  Image again;
  a.denoise(film, again);
  CHECK(again.rgb == one.rgb);
}

TEST_CASE("a noise-free film comes back unchanged", "[denoise]") {
  const Film film = noisyFilm(4, 0.f, 4);
  Denoiser dn(2);
  Image out, prev;
  dn.denoise(film, out);
  dn.preview(film, prev);
  CHECK(error(out) < 1e-3);
  CHECK(error(prev) < 1e-3);
}

TEST_CASE("a film of one sample a pixel gets the preview filter and no estimate", "[denoise]") {
  const Film film = noisyFilm(1, 0.3f, 5);
  Denoiser dn(2);
  Image out;
  const double estimate = dn.denoise(film, out);
  CHECK(out.width == kSize);
  CHECK(std::isinf(estimate));
  CHECK(error(out) < error(film.resolve()));
}
