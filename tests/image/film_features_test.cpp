// The film's feature layers (issue 29): kept only when asked, split into the same halves as the colour,
// merged and serialized like the sums.
#include <catch2/catch.hpp>

#include <cmath>
#include <string>

#include "renderer/core/Error.h"
#include "renderer/image/Film.h"

using namespace lucent;

namespace {
FeatureSample featureOf(int x, int y, std::uint64_t i) {
  FeatureSample f;
  f.albedo = Color(0.1f * float(x), 0.2f + 0.01f * float(i), 0.5f);
  f.normal = Vec3(0.f, float(i & 1), float(y));
  f.depth = 1.f + float(i);
  return f;
}
void fill(Film& film, std::uint64_t first, std::uint64_t count) {
  for (int y = 0; y < film.height(); ++y)
    for (int x = 0; x < film.width(); ++x)
      for (std::uint64_t i = first; i < first + count; ++i)
        film.addSample(x, y, Color(float(i) + 0.5f * float(x)), i, featureOf(x, y, i));
}
}  // namespace

TEST_CASE("a film keeps features only when asked: 48 bytes a pixel without, 156 with variance", "[film][features]") {
  Film plain(4, 4);
  CHECK_FALSE(plain.keepsFeatures());
  CHECK(plain.bytesPerPixel() == 48);
  Film denoising(4, 4);
  denoising.keepSampleVariance();
  denoising.keepFeatures();
  CHECK(denoising.keepsFeatures());
  CHECK(denoising.bytesPerPixel() == 156);
}

TEST_CASE("feature halves follow the colour's octave split", "[film][features]") {
  Film film(2, 1);
  film.keepFeatures();
  fill(film, 0, 8);  // samples [0, 8): A = [0, 4), B = [4, 8)
  const Film::OctaveState o = film.octaveState(1, 0);
  REQUIRE(o.prefixCount == 4);
  const Film::FeaturePixel f = film.featurePixel(1, 0);
  // depth = 1 + i: A's mean 2.5, all 8 samples sum to 8 + 28 = 36.
  CHECK(f.prefix[6] == Approx(2.5f));
  CHECK(f.sum[6] == Approx(36.f));
  CHECK(f.sumSq[6] == Approx(1 + 4 + 9 + 16 + 25 + 36 + 49 + 64));
  // The colour's prefix is over the same samples: i + 0.5 x, A's mean 1.5 + 0.5.
  CHECK(o.prefixMean.x == Approx(2.f));
}

TEST_CASE("range films with features merge to the film of all samples and serialize losslessly", "[film][features]") {
  Film whole(3, 2);
  whole.keepSampleVariance();
  whole.keepFeatures();
  fill(whole, 0, 16);
  // As the farm splits it: [0, 8), then [8, 16) inside one octave.
  Film first(3, 2), second(3, 2);
  for (Film* f : {&first, &second}) f->keepSampleVariance(), f->keepFeatures();
  fill(first, 0, 8);
  fill(second, 8, 8);
  Film merged = Film::deserialize(first.serialize());
  merged.merge(Film::deserialize(second.serialize()));
  for (int y = 0; y < 2; ++y)
    for (int x = 0; x < 3; ++x) {
      const Film::FeaturePixel a = whole.featurePixel(x, y), b = merged.featurePixel(x, y);
      for (int k = 0; k < kFeatureChannels; ++k) {
        CHECK(a.sum[k] == Approx(b.sum[k]));
        CHECK(a.sumSq[k] == Approx(b.sumSq[k]));
        CHECK(a.prefix[k] == Approx(b.prefix[k]));
      }
      CHECK(whole.octaveState(x, y).prefixCount == merged.octaveState(x, y).prefixCount);
    }
  CHECK(merged.keepsFeatures());
  const std::string bytes = whole.serialize();
  CHECK(bytes.size() == whole.serializedSize());
  CHECK(Film::deserialize(bytes).serialize() == bytes);
  // A truncated feature block is an error, not a short film.
  CHECK_THROWS_AS(Film::deserialize(bytes.substr(0, bytes.size() - 4)), Error);
}

TEST_CASE("merging a film without features drops them", "[film][features]") {
  Film a(2, 2), b(2, 2);
  a.keepFeatures();
  fill(a, 0, 2);
  for (int y = 0; y < 2; ++y)
    for (int x = 0; x < 2; ++x) b.addSample(x, y, Color(1.f), 2);
  a.merge(b);
  CHECK_FALSE(a.keepsFeatures());
  CHECK(a.bytesPerPixel() == 48);
}

TEST_CASE("the half model: independent halves are uncorrelated, and it needs two samples", "[film][features]") {
  Film one(4, 4);
  fill(one, 0, 1);
  CHECK_FALSE(one.halfModel().valid);
  Film film(8, 8);
  fill(film, 0, 8);
  const Film::HalfModel h = film.halfModel();
  REQUIRE(h.valid);
  CHECK(h.cov <= 0.0);
  CHECK(h.varA == Approx(h.varB));
  CHECK(h.varMean <= h.varA);
}

// An adaptive job that denoises: converged flags and feature layers in one film (both branches once took
// header flag 2; a film that had both then read its flag bytes as features, or failed).
TEST_CASE("a film with feature layers and converged pixels serializes, streams and merges losslessly",
          "[film][features][adaptive]") {
  Film film(4, 3);
  film.keepFeatures();
  fill(film, 0, 16);
  film.markConverged(1, 0);
  film.markConverged(3, 2);
  film.setCheckedAt(16);
  const std::string bytes = film.serialize();
  CHECK(bytes.size() == film.serializedSize());
  const Film back = Film::deserialize(bytes);
  CHECK(back.keepsFeatures());
  CHECK(back.hasAdaptiveState());
  CHECK(back.convergedPixels() == 2);
  CHECK(back.converged(3, 2));
  CHECK(back.checkedAt() == 16);
  CHECK(back.serialize() == bytes);
  CHECK(back.featurePixel(2, 1).sum[6] == film.featurePixel(2, 1).sum[6]);
  std::string streamed, buffer;
  film.serializeTo([&](std::string_view piece) { streamed += piece; }, buffer, 64);
  CHECK(streamed == bytes);
  // A range after it in the same octave merges onto the converged film as the farm does; the converged
  // pixels' features stay, the others' grow.
  Film range(4, 3);
  range.keepFeatures();
  fill(range, 16, 8);
  Film merged = back;
  merged.merge(range);
  CHECK(merged.keepsFeatures());
  CHECK(merged.convergedPixels() == 2);
  CHECK(merged.featurePixel(0, 0).sum[6] == Approx(film.featurePixel(0, 0).sum[6] + range.featurePixel(0, 0).sum[6]));
  CHECK(Film::deserialize(merged.serialize()).serialize() == merged.serialize());
  // Flag bits beyond variance, adaptive and features are refused.
  std::string bad = bytes;
  bad[20] = char(8);
  CHECK_THROWS_WITH(Film::deserialize(bad), Catch::Contains("unknown flags"));
}
