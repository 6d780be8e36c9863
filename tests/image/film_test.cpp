#include <catch2/catch.hpp>

#include <cmath>
#include <cstring>
#include <vector>

#include "renderer/core/Error.h"
#include "renderer/core/Rng.h"
#include "renderer/core/Sampler.h"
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
      for (int k = 0; k < Film::kOctaves; ++k) {
        const Film::Octave &o = p.octave[k], &r = q.octave[k];
        if (std::memcmp(&o.sum, &r.sum, sizeof(o.sum)) || o.n != r.n || o.index != r.index) return false;
      }
    }
  return true;
}

// Standard normal deviates (Box-Muller).
double gaussian(Pcg32& rng) {
  const double u1 = 1.0 - double(rng.uniform()), u2 = double(rng.uniform());
  return std::sqrt(-2.0 * std::log(u1)) * std::cos(6.283185307179586 * u2);
}

// A film of `size`^2 pixels, each with samples [0, n) of f(sampler) drawn with the Sobol or the
// independent sampler, and the true relative RMSE of its means against the exact integral `exact`.
template <typename F>
double stratifiedFilm(Film& film, int size, int n, SamplerType type, double exact, const F& f) {
  Sampler sampler(type, 5);
  double acc = 0;
  for (int y = 0; y < size; ++y)
    for (int x = 0; x < size; ++x) {
      sampler.startPixel(x, y);
      for (int i = 0; i < n; ++i) {
        sampler.startSample(std::uint64_t(i));
        film.addSample(x, y, Color(float(f(sampler))), std::uint64_t(i));
      }
      const double d = double(film.mean(x, y).x) - exact;
      acc += d * d / (exact * exact + 0.01);
    }
  return std::sqrt(acc / (double(size) * size));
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
  CHECK(film.iidErrorEstimate() == film.errorEstimate());  // no sample index: the i.i.d. estimate
}

TEST_CASE("octave-split error estimate on hand-computed samples", "[film][estimate]") {
  Film film(1, 1);
  CHECK(std::isinf(film.errorEstimate()));
  film.addSample(0, 0, Color(0.f), 0);
  CHECK(std::isinf(film.errorEstimate()));  // one sample: nothing to compare it with
  film.addSample(0, 0, Color(2.f), 1);
  // Two samples: the halves {0} and {2}, (a - b)^2 / 4 = 1 relative to 1^2 + 0.01: the i.i.d. s^2 / n.
  CHECK(film.errorEstimate() == Approx(std::sqrt(1.0 / 1.01)).epsilon(1e-12));
  CHECK(film.errorEstimate() == Approx(film.iidErrorEstimate()).epsilon(1e-12));
  film.addSample(0, 0, Color(0.f), 2);
  film.addSample(0, 0, Color(0.f), 3);
  // Samples 0, 2, 0, 0 (mean 0.5): D(4) = ((1 - 0) / 2)^2 = 1/4, D(2) = ((0 - 2) / 2)^2 = 1: ratio 4,
  // so w = D(4) (4 - 2) / 42 = D(4) / 21, u = D(4) - 7 w, V = u + w = 5/7 D(4).
  const double d4 = 0.25 / (0.25 + 0.01);
  CHECK(film.errorEstimate() == Approx(std::sqrt(5.0 / 7.0 * d4)).epsilon(1e-12));
  CHECK(film.errorRate() == Approx(std::log2((2.0 * (2.0 / 3.0) + 8.0 / 21.0) / (5.0 / 7.0))).epsilon(1e-12));
  // A fifth sample (0.5: the mean stays 0.5) starts the next block [4, 8): N = 4 and r = 1 taken as
  // independent, the one sample with var u N + w N^3.
  film.addSample(0, 0, Color(0.5f), 4);
  const double u = 2.0 / 3.0 * d4, w = d4 / 21.0;
  const double v5 = (16.0 * (u + w) + (4.0 * u + 64.0 * w)) / 25.0;
  CHECK(film.errorEstimate() == Approx(std::sqrt(v5)).epsilon(1e-12));
}

TEST_CASE("octave-split error estimate of i.i.d. Gaussian samples is sigma^2 / n", "[film][estimate]") {
  // Mean 1, sigma 0.5: var(mean) = 0.25 / n, relative to 1 + 0.01. The estimate of 64^2 x 3 terms has a
  // relative noise of about 1 % in variance.
  Pcg32 rng(17);
  for (const int n : {16, 64, 100}) {
    Film film(64, 64);
    for (int y = 0; y < 64; ++y)
      for (int x = 0; x < 64; ++x)
        for (int i = 0; i < n; ++i) {
          const Color c(float(1.0 + 0.5 * gaussian(rng)), float(1.0 + 0.5 * gaussian(rng)), float(1.0 + 0.5 * gaussian(rng)));
          film.addSample(x, y, c, std::uint64_t(i));
        }
    const double expected = std::sqrt(0.25 / n / 1.01);
    INFO("n = " << n << ": estimate " << film.errorEstimate() << ", sigma / sqrt(n) " << expected);
    // 100 = 64 + 36: the partial block [64, 100) is modelled as independent of [0, 64), which for
    // independent samples is exact.
    CHECK(film.errorEstimate() == Approx(expected).epsilon(0.04));
    CHECK(film.errorRate() == Approx(1.0).margin(0.1));
  }
}

TEST_CASE("octave-split error estimate follows the faster error of stratified samples", "[film][estimate]") {
  // A smooth 2D integrand (exact mean 1) on Owen-scrambled Sobol points: var(mean) ~ n^-3, where the
  // i.i.d. s^2 / n falls as n^-1 and overstates the error more and more.
  const double e1 = std::exp(1.0) - 1.0;
  const auto smooth = [e1](Sampler& s) {
    const Vec2 u = s.get2D();
    return std::exp(double(u.x) + double(u.y)) / (e1 * e1);
  };
  // Two 2D pairs coupled by a product: the pairs' own parts stratify, the product of their deviations
  // converges as independent samples (the padded sampler shuffles each pair on its own), so the error
  // falls faster than 1/sqrt(n) at first and then as 1/sqrt(n).
  const auto coupled = [e1](Sampler& s) {
    const Vec2 a = s.get2D(), b = s.get2D();
    return std::exp(double(a.x) + double(a.y)) / (e1 * e1) * (1.0 + 0.6 * (double(b.x) + double(b.y) - 1.0));
  };
  double previousTruth = 0, previousEstimate = 0;
  for (const int n : {16, 64, 256}) {
    Film film(32, 32);
    const double truth = stratifiedFilm(film, 32, n, SamplerType::Sobol, 1.0, smooth);
    const double est = film.errorEstimate(), iid = film.iidErrorEstimate();
    INFO("smooth, n = " << n << ": estimate " << est << ", true " << truth << ", i.i.d. " << iid);
    CHECK(est / truth >= 0.5);
    CHECK(est / truth <= 2.0);
    if (n == 256) CHECK(iid / truth > 10.0);  // what the i.i.d. estimate got wrong
    if (previousTruth > 0) {
      // Both fall by about 4^1.5 = 8 per 4x samples; 1/sqrt(n) would be 2.
      CHECK(previousTruth / truth > 4.0);
      CHECK(previousEstimate / est > 4.0);
    }
    previousTruth = truth, previousEstimate = est;

    Film mixed(32, 32);
    const double t2 = stratifiedFilm(mixed, 32, n, SamplerType::Sobol, 1.0, coupled);
    INFO("coupled, n = " << n << ": estimate " << mixed.errorEstimate() << ", true " << t2 << ", i.i.d. "
                         << mixed.iidErrorEstimate());
    CHECK(mixed.errorEstimate() / t2 >= 0.5);
    CHECK(mixed.errorEstimate() / t2 <= 2.0);

    Film independent(32, 32);
    const double t3 = stratifiedFilm(independent, 32, n, SamplerType::Independent, 1.0, coupled);
    INFO("independent, n = " << n << ": estimate " << independent.errorEstimate() << ", true " << t3);
    CHECK(independent.errorEstimate() / t3 >= 0.8);
    CHECK(independent.errorEstimate() / t3 <= 1.25);
  }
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

TEST_CASE("films of sample ranges across octaves merge in range order into the film of all samples", "[film]") {
  // Ranges as the Redis scheduler issues them, crossing octave boundaries ([0,5), [5,13), [13,40),
  // [40,77)); the merged octave sums, and so the error estimate, equal a single film's, bitwise.
  const std::uint64_t cuts[] = {0, 5, 13, 40, 77};
  Film all(6, 3), merged(6, 3);
  Pcg32 rng(5);
  std::vector<Film> parts;
  for (int r = 0; r < 4; ++r) {
    Film part(6, 3);
    for (int y = 0; y < 3; ++y)
      for (int x = 0; x < 6; ++x)
        for (std::uint64_t i = cuts[r]; i < cuts[r + 1]; ++i) {
          const Color c(float(rng.next() % 256) / 64.f, float(rng.next() % 256) / 64.f, float(rng.next() % 256) / 64.f);
          all.addSample(x, y, c, i);
          part.addSample(x, y, c, i);
        }
    parts.push_back(std::move(part));
  }
  for (const Film& part : parts) merged.merge(Film::deserialize(part.serialize()));
  CHECK(bitwiseEqual(merged, all));
  CHECK(merged.errorEstimate() == all.errorEstimate());
  // 77 samples: octaves 6 ([64, 77), partial), 5 and 4 are kept; octave 3 was replaced in its slot.
  const Film::Pixel& p = merged.pixel(2, 1);
  CHECK(p.octave[6 % 3].index == 6);
  CHECK(p.octave[6 % 3].n == 13);
  CHECK(p.octave[5 % 3].n == 32);
  CHECK(p.octave[4 % 3].index == 4);
  CHECK(std::isfinite(merged.errorEstimate()));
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
  // Version 1 had no octave sums: rejected with a message that says so.
  std::string version1 = bytes;
  version1[8] = 1;
  CHECK_THROWS_WITH(Film::deserialize(version1), Catch::Contains("version 1"));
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

  // Octave sums: round trip, and inconsistent slots rejected.
  Film indexed(2, 1);
  for (std::uint64_t i = 0; i < 11; ++i) indexed.addSample(int(i % 2), 0, Color(float(i), 1.f, 2.f), i);
  const std::string ib = indexed.serialize();
  CHECK(bitwiseEqual(Film::deserialize(ib), indexed));
  // Pixel 0 (samples 0, 2, ..., 10: octaves 1, 2 and 3 in slots 1, 2, 0): header 20 bytes, 6 doubles + n
  // = 56, slot mask at 76 (0b111: all used, none equal to the totals), then slot 0: i8 index at 77,
  // 3 doubles at 78, u32 n at 102.
  REQUIRE(indexed.pixel(0, 0).octave[0].index == 3);
  REQUIRE(std::uint8_t(ib[76]) == 0b111);
  REQUIRE(ib[77] == 3);
  std::string wrongSlot = ib;
  wrongSlot[77] = 4;  // octave 4 does not live in slot 0
  CHECK_THROWS_AS(Film::deserialize(wrongSlot), Error);
  std::string tooMany = ib;
  const std::uint32_t many = 9;  // octave 3 holds at most 8 samples
  std::memcpy(&tooMany[102], &many, 4);
  CHECK_THROWS_AS(Film::deserialize(tooMany), Error);
  std::string nanOctave = ib;
  std::memcpy(&nanOctave[78], &nan, 8);
  CHECK_THROWS_AS(Film::deserialize(nanOctave), Error);
  std::string equalUnused = ib;
  equalUnused[76] = char(0b1000 | 0b110);  // "slot 0 equals the totals" without slot 0 in use
  CHECK_THROWS_AS(Film::deserialize(equalUnused), Error);

  // A range film whose samples all lie in one octave (here [8, 16): octave 3) stores no octave sums:
  // 56 + 1 + 1 bytes per pixel, and still round-trips bit for bit (merging it is what the Redis queue
  // does with every range but the first).
  Film range(3, 2);
  for (std::uint64_t i = 8; i < 16; ++i)
    for (int y = 0; y < 2; ++y)
      for (int x = 0; x < 3; ++x) range.addSample(x, y, Color(float(i) * 0.1f, float(x), float(y)), i);
  const std::string rb = range.serialize();
  CHECK(rb.size() == 20 + 6 * (56 + 1 + 1));
  CHECK(bitwiseEqual(Film::deserialize(rb), range));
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
