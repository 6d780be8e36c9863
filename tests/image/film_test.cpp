#include <catch2/catch.hpp>

#include <cmath>
#include <cstring>

#include "renderer/core/Error.h"
#include "renderer/core/Rng.h"
#include "renderer/image/Film.h"

using namespace lucent;

namespace {
bool bitwiseEqual(const Film& a, const Film& b) {
  if (a.width() != b.width() || a.height() != b.height()) return false;
  for (int y = 0; y < a.height(); ++y)
    for (int x = 0; x < a.width(); ++x) {
      const Film::Pixel &p = a.pixel(x, y), &q = b.pixel(x, y);
      if (std::memcmp(&p.sum, &q.sum, sizeof(p.sum)) || std::memcmp(&p.sumSq, &q.sumSq, sizeof(p.sumSq)) || p.n != q.n)
        return false;
    }
  return true;
}
}  // namespace

TEST_CASE("film error estimate matches the contract formula on hand-computed samples", "[film]") {
  Film film(2, 1);
  // Pixel 0: samples 1 and 3 in every channel: mean 2, s^2 = 2, var(mean) = 1 -> 1 / (4 + 0.01).
  film.addSample(0, 0, Color(1.f));
  film.addSample(0, 0, Color(3.f));
  // Pixel 1: red 0,0,0,4 (mean 1, s^2 = 4, var(mean) = 1 -> 1/1.01); green/blue constant 0.5 -> 0.
  for (int i = 0; i < 3; ++i) film.addSample(1, 0, Color(0.f, 0.5f, 0.5f));
  film.addSample(1, 0, Color(4.f, 0.5f, 0.5f));
  const double expected = std::sqrt((3.0 / 4.01 + 1.0 / 1.01) / 6.0);
  CHECK(film.errorEstimate() == Approx(expected).epsilon(1e-12));
}

TEST_CASE("film error estimate tracks sigma / sqrt(n) for noisy samples", "[film]") {
  // Uniform samples in [0, 2]: mean 1, variance 1/3; expected error sqrt(1/(3 n) / 1.01).
  const int n = 64;
  Film film(32, 32);
  Pcg32 rng(7);
  for (int y = 0; y < 32; ++y)
    for (int x = 0; x < 32; ++x)
      for (int i = 0; i < n; ++i) film.addSample(x, y, Color(2.f * rng.uniform(), 2.f * rng.uniform(), 2.f * rng.uniform()));
  const double expected = std::sqrt(1.0 / (3.0 * n) / 1.01);
  CHECK(film.errorEstimate() == Approx(expected).epsilon(0.03));
}

TEST_CASE("film error estimate without variance information is infinite", "[film]") {
  Film film(4, 4);
  CHECK(std::isinf(film.errorEstimate()));
  for (int y = 0; y < 4; ++y)
    for (int x = 0; x < 4; ++x) film.addSample(x, y, Color(1.f));
  CHECK(std::isinf(film.errorEstimate()));
  for (int y = 0; y < 4; ++y)
    for (int x = 0; x < 4; ++x) film.addSample(x, y, Color(1.f));
  CHECK(film.errorEstimate() == 0.0);
}

TEST_CASE("merging films of disjoint samples equals one film of all samples, bitwise", "[film]") {
  // Dyadic sample values make every partial sum exact, so any correct merge is bitwise identical.
  Film all(8, 4), a(8, 4), b(8, 4);
  Pcg32 rng(3);
  for (int i = 0; i < 200; ++i)
    for (int y = 0; y < 4; ++y)
      for (int x = 0; x < 8; ++x) {
        const Color c(float(rng.next() % 256) / 64.f, float(rng.next() % 256) / 64.f, float(rng.next() % 256) / 64.f);
        all.addSample(x, y, c);
        (i < 77 ? a : b).addSample(x, y, c);
      }
  a.merge(b);
  CHECK(bitwiseEqual(a, all));
  Film wrong(4, 8);
  CHECK_THROWS_AS(a.merge(wrong), Error);
}

TEST_CASE("film serialize/deserialize round-trips exactly and rejects malformed data", "[film]") {
  Film film(5, 3);
  Pcg32 rng(11);
  for (int i = 0; i < 50; ++i)
    film.addSample(int(rng.next() % 5), int(rng.next() % 3), Color(rng.uniform(), rng.uniform() * 1e6f, 1e-20f * rng.uniform()));
  const std::string bytes = film.serialize();
  const Film back = Film::deserialize(bytes);
  CHECK(bitwiseEqual(back, film));
  CHECK(back.serialize() == bytes);

  CHECK_THROWS_AS(Film::deserialize(""), Error);
  CHECK_THROWS_AS(Film::deserialize(bytes.substr(0, bytes.size() - 1)), Error);
  CHECK_THROWS_AS(Film::deserialize(bytes + "x"), Error);
  std::string badMagic = bytes;
  badMagic[0] = 'X';
  CHECK_THROWS_AS(Film::deserialize(badMagic), Error);
  std::string badVersion = bytes;
  badVersion[8] = 9;
  CHECK_THROWS_AS(Film::deserialize(badVersion), Error);
  std::string hugeSize = bytes;
  const std::int32_t big = 1 << 30;
  std::memcpy(&hugeSize[12], &big, 4);
  CHECK_THROWS_AS(Film::deserialize(hugeSize), Error);
  std::string negSize = bytes;
  const std::int32_t neg = -5;
  std::memcpy(&negSize[16], &neg, 4);
  CHECK_THROWS_AS(Film::deserialize(negSize), Error);
  std::string nanSum = bytes;
  const double nan = std::nan("");
  std::memcpy(&nanSum[20], &nan, 8);
  CHECK_THROWS_AS(Film::deserialize(nanSum), Error);
}

TEST_CASE("accum_precision: 1e7 samples of 1e-3 keep the mean (double sums)", "[film]") {
  Film film(1, 1);
  for (int i = 0; i < 10'000'000; ++i) film.addSample(0, 0, Color(1e-3f));
  const double mean = film.pixel(0, 0).sum.x / double(film.pixel(0, 0).n);
  CHECK(std::abs(mean - double(1e-3f)) / double(1e-3f) < 1e-9);
  CHECK(film.mean(0, 0).x == Approx(1e-3f).epsilon(1e-6));
}

TEST_CASE("film clear keeps the allocation - resolve gives per-pixel means", "[film]") {
  Film film(3, 2);
  film.addSample(1, 1, Color(1.f, 2.f, 3.f));
  film.addSample(1, 1, Color(3.f, 2.f, 1.f));
  Image img = film.resolve();
  REQUIRE(img.width == 3);
  REQUIRE(img.height == 2);
  CHECK(img.at(1, 1) == Color(2.f, 2.f, 2.f));
  CHECK(img.at(0, 0) == Color(0.f));
  CHECK(film.totalSamples() == 2);
  const Film::Pixel* before = &film.pixel(0, 0);
  film.clear();
  CHECK(&film.pixel(0, 0) == before);
  CHECK(film.totalSamples() == 0);
  const float* buf = img.rgb.data();
  film.resolveInto(img);
  CHECK(img.rgb.data() == buf);
  CHECK(img.at(1, 1) == Color(0.f));
  CHECK_THROWS_AS(Film(-1, 4), Error);
  CHECK_THROWS_AS(Film(100000, 1), Error);
}
