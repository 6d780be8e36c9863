#include <catch2/catch.hpp>

#include <cmath>
#include <cstring>
#include <thread>
#include <vector>

#include "renderer/core/Error.h"
#include "renderer/core/Rng.h"
#include "renderer/core/Sampler.h"
#include "renderer/image/Film.h"

using namespace lucent;

namespace {
// Every sum, count, octave state and folded contrast (the serialized form holds all of them).
bool bitwiseEqual(const Film& a, const Film& b) { return a.serialize() == b.serialize(); }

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
  Film film(2, 1, Film::Variance::Keep);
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
  Film film(32, 32, Film::Variance::Keep);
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
  CHECK(std::isinf(film.iidErrorEstimate()));  // no sums of squares kept
  Film withSquares(1, 1, Film::Variance::Keep);
  withSquares.addSample(0, 0, Color(0.f), 0);
  withSquares.addSample(0, 0, Color(2.f), 1);
  CHECK(withSquares.errorEstimate() == Approx(withSquares.iidErrorEstimate()).epsilon(1e-12));
  film.addSample(0, 0, Color(0.4f), 2);
  film.addSample(0, 0, Color(0.4f), 3);
  // Samples 0, 2, 0.4, 0.4 (mean 0.7). Level 0 (live octave 1): halves {0, 2} and {0.4, 0.4}, means 1 and
  // 0.4: D0 = (1 - 0.4)^2 / 4 / (0.7^2 + 0.01) = 0.18. Level 1 (octave 0, folded when the pixel left it,
  // relative to its mean then, 1): D1 = (0 - 2)^2 / 4 / (1 + 0.01). D1 / D0 = 5.5, between 2 and 8 (where
  // w would reach D0 / 7): w = D0 (D1 / D0 - 2) / 42, u = D0 - 7 w, V = u + w.
  const double d0 = 0.09 / (0.49 + 0.01), d1 = 1.0 / 1.01;
  const double w = d0 * (d1 / d0 - 2.0) / 42.0, u = d0 - 7.0 * w;
  CHECK(film.errorEstimate() == Approx(std::sqrt(u + w)).epsilon(1e-6));
  CHECK(film.errorRate() == Approx(std::log2((2.0 * u + 8.0 * w) / (u + w))).epsilon(1e-6));
  CHECK(film.octaveState(0, 0).live == 1);
  CHECK(film.octaveState(0, 0).prefixCount == 2);
  // A fifth sample (0.7: the mean stays 0.7) starts the next block [4, 8): octave 1 is folded with the
  // same mean, so the levels keep their values; N = 4 and r = 1 taken as independent, the one sample with
  // var u N + w N^3.
  film.addSample(0, 0, Color(0.7f), 4);
  const double v5 = (16.0 * (u + w) + (4.0 * u + 64.0 * w)) / 25.0;
  CHECK(film.errorEstimate() == Approx(std::sqrt(v5)).epsilon(1e-6));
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
    Film film(32, 32, Film::Variance::Keep);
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
  Film film(4, 4, Film::Variance::Keep);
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
  Film all(8, 4, Film::Variance::Keep), a(8, 4, Film::Variance::Keep), b(8, 4, Film::Variance::Keep);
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
  CHECK(a.pixel(3, 2).sumSq == all.pixel(3, 2).sumSq);
  CHECK(a.pixel(3, 2).sumSq.x > 0.0);
  Film wrong(4, 8);
  CHECK_THROWS_AS(a.merge(wrong), Error);
}

TEST_CASE("films of sample ranges merge in range order into the film of all samples", "[film]") {
  // Ranges as the Redis scheduler issues them: the first from 0, every later one inside one octave
  // ([0,16), [16,32), [32,48), [48,64), [64,77)); the merged sums, octave states and folded contrasts, and
  // so the error estimate, equal a single film's, bitwise.
  const std::uint64_t cuts[] = {0, 16, 32, 48, 64, 77};
  Film all(6, 3), merged(6, 3);
  // Dyadic values, a function of (pixel, index): every partial sum is exact.
  auto value = [](int x, int y, std::uint64_t i) {
    Pcg32 r(std::uint64_t(x) * 131u + std::uint64_t(y) * 7u + i * 1009u);
    return Color(float(r.next() % 256) / 64.f, float(r.next() % 256) / 64.f, float(r.next() % 256) / 64.f);
  };
  std::vector<Film> parts;
  for (int r = 0; r < 5; ++r) {
    Film part(6, 3);
    for (int y = 0; y < 3; ++y)
      for (int x = 0; x < 6; ++x)
        for (std::uint64_t i = cuts[r]; i < cuts[r + 1]; ++i) {
          const Color c = value(x, y, i);
          all.addSample(x, y, c, i);
          part.addSample(x, y, c, i);
        }
    if (r > 0) CHECK(part.octaveState(1, 1).prefixCount == 0);  // a range film: no prefix of its own
    parts.push_back(std::move(part));
  }
  for (const Film& part : parts) merged.merge(Film::deserialize(part.serialize()));
  CHECK(bitwiseEqual(merged, all));
  CHECK(merged.errorEstimate() == all.errorEstimate());
  CHECK(std::isfinite(merged.errorEstimate()));
  // 77 samples: the live octave is 6 ([64, 77)), after a prefix of 64.
  CHECK(merged.octaveState(2, 1).live == 6);
  CHECK(merged.octaveState(2, 1).prefixCount == 64);
  CHECK(merged.pixel(2, 1).n == 77);

  // Ranges that cross octaves ([0,5), [5,13), ...) still merge to the exact sums (dyadic values: the
  // same bits), but lose the contrast of the octaves they cut.
  const std::uint64_t odd[] = {0, 5, 13, 40, 77};
  Film oddMerged(6, 3);
  for (int r = 0; r < 4; ++r) {
    Film part(6, 3);
    for (int y = 0; y < 3; ++y)
      for (int x = 0; x < 6; ++x)
        for (std::uint64_t i = odd[r]; i < odd[r + 1]; ++i) part.addSample(x, y, value(x, y, i), i);
    oddMerged.merge(part);
  }
  for (int y = 0; y < 3; ++y)
    for (int x = 0; x < 6; ++x) {
      CHECK(oddMerged.pixel(x, y).sum == all.pixel(x, y).sum);
      CHECK(oddMerged.pixel(x, y).n == 77);
    }
  // Every later range cut its octave, so no contrast is left: the estimate is unknown, not a wrong number.
  CHECK(std::isinf(oddMerged.errorEstimate()));
}

TEST_CASE("film serializeTo streams the bytes of serialize() in bounded pieces", "[film]") {
  // Pixels of every serialized shape: empty, in a live octave with and without a prefix, with sums of
  // squares; folded octaves in the header.
  for (const auto variance : {Film::Variance::Off, Film::Variance::Keep}) {
    Film film(40, 30, variance);
    Pcg32 rng(5);
    for (std::uint64_t i = 0; i < 9; ++i)
      for (int y = 0; y < 30; ++y)
        for (int x = 0; x < 40; ++x)
          if ((x + y) % 7 != 0 && (i < 3 || x % 2 == 0)) film.addSample(x, y, Color(rng.uniform(), 2.f * rng.uniform(), 0.5f), i);
    film.addSample(1, 1, Color(1.f, 0.f, 0.f));  // a prefix spoiled by an unindexed sample
    const std::string bytes = film.serialize();
    CHECK(film.serializedSize() == bytes.size());
    for (const std::size_t chunk : {std::size_t(1), std::size_t(1000), std::size_t(1) << 20}) {
      std::string streamed, buffer;
      std::size_t pieces = 0, largest = 0;
      film.serializeTo([&](std::string_view piece) {
        streamed += piece;
        ++pieces;
        largest = std::max(largest, piece.size());
      }, buffer, chunk);
      CHECK(streamed == bytes);
      // At most one chunk in flight (the floor is one header and one pixel), never the whole film.
      CHECK(buffer.size() <= std::max<std::size_t>(chunk, 64 * 25 + 26 + 32 + 70));
      CHECK(largest <= buffer.size());
      if (chunk < bytes.size()) CHECK(pieces > 1);
    }
  }
}

TEST_CASE("film serialize/deserialize round-trips exactly and rejects malformed data", "[film]") {
  Film film(5, 3, Film::Variance::Keep);
  Pcg32 rng(11);
  for (int i = 0; i < 50; ++i)
    film.addSample(int(rng.next() % 5), int(rng.next() % 3), Color(rng.uniform(), rng.uniform() * 1e6f, 1e-20f * rng.uniform()));
  film.addSample(0, 0, Color(0.25f, 0.5f, 1.f));
  const std::string bytes = film.serialize();
  const Film back = Film::deserialize(bytes);
  CHECK(bitwiseEqual(back, film));
  CHECK(back.keepsVariance());
  CHECK(back.pixel(0, 0).sumSq == film.pixel(0, 0).sumSq);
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
  // Versions 1 and 2 (before the compact octave state): rejected with a message that says so.
  for (const char v : {1, 2}) {
    std::string old = bytes;
    old[8] = v;
    CHECK_THROWS_WITH(Film::deserialize(old), Catch::Contains("version " + std::to_string(int(v))) &&
                                                  Catch::Contains("no longer supported"));
  }
  std::string hugeSize = bytes;
  const std::int32_t big = 1 << 30;
  std::memcpy(&hugeSize[12], &big, 4);
  CHECK_THROWS_AS(Film::deserialize(hugeSize), Error);
  std::string negSize = bytes;
  const std::int32_t neg = -5;
  std::memcpy(&negSize[16], &neg, 4);
  CHECK_THROWS_AS(Film::deserialize(negSize), Error);
  std::string badFlags = bytes;
  badFlags[20] = 4;
  CHECK_THROWS_AS(Film::deserialize(badFlags), Error);
  // Header 22 bytes (no folds in an index-less film), pixel 0: u32 n at 22, sums at 26.
  REQUIRE(bytes[21] == 0);
  REQUIRE(film.pixel(0, 0).n > 0);
  std::string nanSum = bytes;
  const double nan = std::nan("");
  std::memcpy(&nanSum[26], &nan, 8);
  CHECK_THROWS_AS(Film::deserialize(nanSum), Error);

  // Octave state and folded contrasts: round trip, and inconsistent ones rejected.
  Film indexed(2, 1);
  for (std::uint64_t i = 0; i < 11; ++i) indexed.addSample(int(i % 2), 0, Color(float(i), 1.f, 2.f), i);
  const std::string ib = indexed.serialize();
  CHECK(bitwiseEqual(Film::deserialize(ib), indexed));
  // Pixel 0 holds samples 0, 2, ..., 10: octaves 1 and 2 were folded, 3 is live after 4 samples. Header
  // 22 bytes, folds at 22 (2 x 25 bytes: u8 octave, u64 fraction, u64 integer part, u64 terms), pixel 0 at
  // 72: u32 n, 3 doubles, i8 live at 100, u32 prefix count at 101, 3 floats at 105.
  REQUIRE(std::uint8_t(ib[21]) == 2);
  REQUIRE(ib[22] == 1);
  REQUIRE(ib[47] == 2);
  REQUIRE(ib[100] == 3);
  REQUIRE(indexed.octaveState(0, 0).prefixCount == 4);
  std::string wrongOrder = ib;
  wrongOrder[47] = 1;  // folds must be in increasing octave order
  CHECK_THROWS_AS(Film::deserialize(wrongOrder), Error);
  std::string noTerms = ib;
  std::memset(&noTerms[22 + 17], 0, 8);
  CHECK_THROWS_AS(Film::deserialize(noTerms), Error);
  std::string badLive = ib;
  badLive[100] = 70;
  CHECK_THROWS_AS(Film::deserialize(badLive), Error);
  std::string emptyOctave = ib;
  const std::uint32_t six = 6;  // a prefix of all 6 samples leaves the live octave empty
  std::memcpy(&emptyOctave[101], &six, 4);
  CHECK_THROWS_AS(Film::deserialize(emptyOctave), Error);
  std::string overfull = ib;
  const std::uint32_t n100 = 100;  // 100 samples with a prefix of 4: 96 in octave 3 (at most 8)
  std::memcpy(&overfull[72], &n100, 4);
  CHECK_THROWS_AS(Film::deserialize(overfull), Error);
  std::string nanPrefix = ib;
  const float fnan = std::nanf("");
  std::memcpy(&nanPrefix[105], &fnan, 4);
  CHECK_THROWS_AS(Film::deserialize(nanPrefix), Error);

  // A range film whose samples all lie in one octave (here [8, 16): octave 3) stores no prefix:
  // 4 + 24 + 1 + 4 bytes per pixel, and still round-trips bit for bit (merging it is what the Redis queue
  // does with every range but the first).
  Film range(3, 2);
  for (std::uint64_t i = 8; i < 16; ++i)
    for (int y = 0; y < 2; ++y)
      for (int x = 0; x < 3; ++x) range.addSample(x, y, Color(float(i) * 0.1f, float(x), float(y)), i);
  const std::string rb = range.serialize();
  CHECK(rb.size() == 22 + 6 * 33);
  CHECK(bitwiseEqual(Film::deserialize(rb), range));
}

TEST_CASE("film memory: 48 bytes a pixel, 72 with sums of squares", "[film]") {
  CHECK(Film(4, 4).bytesPerPixel() == 48);
  CHECK(Film(4, 4, Film::Variance::Keep).bytesPerPixel() == 72);
  Film f(4, 4);
  f.keepSampleVariance();
  CHECK(f.bytesPerPixel() == 72);
}

TEST_CASE("folded contrasts are the same bits whatever the order and threads that fold them", "[film]") {
  // Every pixel folds into striped fixed-point sums as it leaves an octave; 4 threads on interleaved
  // pixel columns give the bits of one thread on all.
  const int w = 64, h = 48, n = 33;
  auto value = [](int x, int y, int i) {
    Pcg32 r(std::uint64_t(x) * 7919u + std::uint64_t(y) * 104729u + std::uint64_t(i));
    return Color(r.uniform() * 3.f, r.uniform(), r.uniform() * r.uniform());
  };
  Film one(w, h), four(w, h);
  for (int y = 0; y < h; ++y)
    for (int x = 0; x < w; ++x)
      for (int i = 0; i < n; ++i) one.addSample(x, y, value(x, y, i), std::uint64_t(i));
  std::vector<std::thread> threads;
  for (int t = 0; t < 4; ++t)
    threads.emplace_back([&, t] {
      for (int x = w - 1 - t; x >= 0; x -= 4)  // reverse order, other pixels per thread
        for (int y = h - 1; y >= 0; --y)
          for (int i = 0; i < n; ++i) four.addSample(x, y, value(x, y, i), std::uint64_t(i));
    });
  for (auto& t : threads) t.join();
  CHECK(bitwiseEqual(one, four));
  CHECK(one.errorEstimate() == four.errorEstimate());
  CHECK(std::isfinite(one.errorEstimate()));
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
  film.clear();
  CHECK(film.totalSamples() == 0);
  CHECK(film.serialize() == Film(3, 2).serialize());
  const float* buf = img.rgb.data();
  film.resolveInto(img);
  CHECK(img.rgb.data() == buf);
  CHECK(img.at(1, 1) == Color(0.f));
  CHECK_THROWS_AS(Film(-1, 4), Error);
  CHECK_THROWS_AS(Film(100000, 1), Error);
}

TEST_CASE("film preview: box filter of the pixel means at a bounded size", "[film]") {
  Film film(5, 3);
  for (int y = 0; y < 3; ++y)
    for (int x = 0; x < 5; ++x) {
      film.addSample(x, y, Color(float(x), float(y), 1.f), 0);
      film.addSample(x, y, Color(float(x), float(y), 3.f), 1);  // means (x, y, 2)
    }
  Image img;
  CHECK(film.resolvePreviewInto(img, 15) == 1);  // fits: the full image
  CHECK(img.width == 5);
  CHECK(img.at(4, 2) == Color(4.f, 2.f, 2.f));
  // 4 pixels at most: 2x2 blocks give 3x2 = 6, 3x3 blocks 2x1.
  CHECK(film.resolvePreviewInto(img, 4) == 3);
  REQUIRE(img.width == 2);
  REQUIRE(img.height == 1);
  CHECK(img.at(0, 0).x == Approx(1.0));  // x in {0, 1, 2}
  CHECK(img.at(1, 0).x == Approx(3.5));  // the edge block: x in {3, 4}
  CHECK(img.at(1, 0).y == Approx(1.0));
  CHECK(img.at(1, 0).z == Approx(2.0));
  // A 3840x2160 film previews at 1920x1080 under the server's default bound.
  Film big(3840, 2160);
  CHECK(big.resolvePreviewInto(img, 1920 * 1080) == 2);
  CHECK(img.width == 1920);
  CHECK(img.height == 1080);
}

TEST_CASE("film adaptive state: converged flags in the padding, serialized, merged, in the estimate", "[film][adaptive]") {
  CHECK(Film(4, 4).bytesPerPixel() == 48);  // the flag costs no memory
  // 32 x 32 pixels, 32 independent samples each (random values: no stratification), columns 0..7 noisy.
  Film film(32, 32);
  Pcg32 rng(3);
  const auto value = [&](int x) {
    const float k = x < 8 ? 0.4f : 0.05f;
    const float r = rng.uniform(), g = rng.uniform();
    return Color(0.5f + k * r, 0.5f + k * g, 0.5f + k * rng.uniform());
  };
  for (std::uint64_t i = 0; i < 32; ++i)
    for (int y = 0; y < 32; ++y)
      for (int x = 0; x < 32; ++x) film.addSample(x, y, value(x), i);
  const double before = film.errorEstimate();
  CHECK(!film.hasAdaptiveState());
  const std::string plain = film.serialize();

  // Converging the quiet pixels: each keeps its own split term, the rest keep the octave model.
  // For independent samples both are unbiased estimates of the same mean: converging changes little.
  Film converged = film;
  for (int y = 0; y < 32; ++y)
    for (int x = 8; x < 32; ++x) converged.markConverged(x, y);
  converged.markConverged(9, 1);  // idempotent
  converged.setCheckedAt(32);
  CHECK(converged.convergedPixels() == 768);
  CHECK(converged.converged(12, 3));
  CHECK(!converged.converged(7, 3));
  CHECK(converged.hasAdaptiveState());
  const double after = converged.errorEstimate();
  CHECK(after == Approx(before).epsilon(0.15));
  // All converged: the estimate is the pixels' own frozen terms, again about the same.
  Film all = converged;
  for (int y = 0; y < 32; ++y)
    for (int x = 0; x < 8; ++x) all.markConverged(x, y);
  CHECK(all.convergedPixels() == 1024);
  CHECK(all.errorEstimate() == Approx(before).epsilon(0.15));

  // Serialized with bit 1: one flag byte a pixel and the adaptive header; exact round trip.
  const std::string bytes = converged.serialize();
  CHECK(bytes.size() == plain.size() + 1024 + 32);
  CHECK(converged.serializedSize() == bytes.size());
  const Film back = Film::deserialize(bytes);
  CHECK(back.serialize() == bytes);
  CHECK(back.convergedPixels() == 768);
  CHECK(back.checkedAt() == 32);
  CHECK(back.errorEstimate() == after);
  std::string streamed, buffer;
  converged.serializeTo([&](std::string_view piece) { streamed += piece; }, buffer, 64);
  CHECK(streamed == bytes);
  // Bad pixel flags and frozen terms beyond the converged pixels are rejected.
  std::string bad = bytes;
  const std::size_t firstPixel = 22 + 25 * std::size_t(std::uint8_t(bytes[21])) + 32;
  bad[firstPixel] = char(4);
  CHECK_THROWS_WITH(Film::deserialize(bad), Catch::Contains("pixel flags"));
  Film noFlags = film;
  noFlags.setCheckedAt(32);
  std::string lying = noFlags.serialize();
  const std::size_t terms = 22 + 25 * std::size_t(std::uint8_t(lying[21])) + 24;
  lying[terms] = char(3);  // frozen terms of a pixel, with no pixel converged
  CHECK_THROWS_WITH(Film::deserialize(lying), Catch::Contains("frozen"));

  // A range film's flags (from the merged film before it) converge the merged film's pixels with the
  // samples it holds, as if the test had run on it: the same state as marking them directly.
  Film merged = film;
  Film range(32, 32);
  range.copyConvergenceFrom(converged);
  for (std::uint64_t i = 32; i < 48; ++i)
    for (int y = 0; y < 32; ++y) range.addSample(0, y, Color(0.7f), i);
  merged.merge(range);
  Film direct = film;
  for (int y = 0; y < 32; ++y)
    for (int x = 8; x < 32; ++x) direct.markConverged(x, y);
  direct.setCheckedAt(32);
  for (std::uint64_t i = 32; i < 48; ++i)
    for (int y = 0; y < 32; ++y) direct.addSample(0, y, Color(0.7f), i);
  CHECK(merged.serialize() == direct.serialize());
  CHECK(merged.pixel(12, 2).n == 32);
  CHECK(merged.pixel(0, 2).n == 48);
  // clear() forgets it all.
  merged.clear();
  CHECK(!merged.hasAdaptiveState());
  CHECK(merged.convergedPixels() == 0);
}
