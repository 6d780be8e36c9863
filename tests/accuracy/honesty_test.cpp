// Per-job honesty (issue 7): the film's error estimate against the true error, stop conditions, the ETA
// made at a quarter of the job, and progress under target_error.
#include <catch2/catch.hpp>

#include <cmath>
#include <cstdio>
#include <string>
#include <vector>

#include "tests/accuracy/AccuracyHarness.h"

using namespace lucent;
using namespace lucent::accuracy;

namespace {

struct PassLog {
  std::vector<PassReport> passes;
  std::vector<double> eta, progress;
  std::vector<std::string> stop;
};

PassCallback logger(PassLog& log) {
  return [&log](const Film&, const RenderReport& r) {
    log.passes.push_back(r.passes.back());
    log.eta.push_back(r.eta_seconds);
    log.progress.push_back(r.progress);
    log.stop.push_back(r.stop_reason);
  };
}

}  // namespace

namespace {

struct HonestyCase {
  const char* name;
  int spp;     // the job under test
  int refSpp;  // the reference (another seed)
  SamplerType sampler = SamplerType::Sobol;
};

struct HonestyResult {
  double own = 0, truth = 0, iid = 0;
};

// Renders the reference and the job, prints both errors, and checks the 0.5-2 ratio.
HonestyResult checkHonesty(const HonestyCase& c, SceneDesc s) {
  s.render.sampler = c.sampler;
  s.render.spp = c.refSpp;
  s.render.seed = 1000;
  const Rendered ref = renderScene(s);
  s.render.spp = c.spp;
  s.render.seed = 7;
  const Rendered job = renderScene(s);
  REQUIRE(job.report.passes.size() >= 2);
  const double own = job.report.passes.back().error;
  const double truth = trueError(job.image, ref.image, ref.ownError);
  std::printf("honesty %-12s %-11s spp %3d: estimate %.3g true %.3g (reference %d spp, own %.3g) ratio %.2f; "
              "i.i.d. estimate %.3g (ratio %.2f), rate %.2f (reference %.2f)\n",
              c.name, std::string(samplerName(c.sampler)).c_str(), c.spp, own, truth, c.refSpp, ref.ownError, own / truth, job.iidError, job.iidError / truth, job.rate, ref.rate);
  INFO(c.name << ": estimate " << own << ", true " << truth << ", reference error " << ref.ownError);
  REQUIRE(std::isfinite(own));
  REQUIRE(truth > 0);
  CHECK(own / truth >= 0.5);
  CHECK(own / truth <= 2.0);
  return {own, truth, job.iidError};
}

HonestyResult checkHonesty(const HonestyCase& c) { return checkHonesty(c, exampleScene(c.name, 48)); }

}  // namespace

TEST_CASE("error estimate is within 0.5-2x of the true relative RMSE", "[accuracy][honesty]") {
  SECTION("cornell") { checkHonesty({"cornell", 16, 256}); }
  SECTION("materials") { checkHonesty({"materials", 16, 256}); }
  SECTION("obj_demo") { checkHonesty({"obj_demo", 16, 256}); }
  // The estimate does not know the sampler: independent samples must come out right as well.
  SECTION("cornell, independent") { checkHonesty({"cornell", 16, 256, SamplerType::Independent}); }
  SECTION("materials, independent") { checkHonesty({"materials", 16, 256, SamplerType::Independent}); }
  SECTION("obj_demo, independent") { checkHonesty({"obj_demo", 16, 256, SamplerType::Independent}); }
}

// Formerly known failures, now strict:
// - textured.json: the point light used to be chosen by power against the directional and environment
//   lights, whose "power" is their flux through the bounding disk of a 40 x 220 floor, so it was picked
//   with a probability of about 1/200 and its rare samples were fireflies of hundreds of times the pixel
//   value (estimate 0.15 where the truth was > 1.5). Light selection is now half power, half uniform.
// - raster_demo.json: raster passes ignored render.seed, so the "independent" reference repeated the
//   measured job's jitter; the seed now rotates the jitter sequence.
TEST_CASE("error estimate honesty on textured and raster scenes", "[accuracy][honesty]") {
  SECTION("textured") { checkHonesty({"textured", 16, 256}); }
  SECTION("raster_demo") { checkHonesty({"raster_demo", 8, 128}); }
  SECTION("textured, independent") { checkHonesty({"textured", 16, 256, SamplerType::Independent}); }
}

// One diffuse plane filling the view under a small spherical area light out of view, direct light only:
// a smooth integrand in each 2D pair of sampler dimensions (pixel jitter, point on the light), where
// Owen-scrambled Sobol converges much faster than 1/n.
SceneDesc directLightScene() {
  SceneDesc s = parseScene(R"({
    "film": {"width": 48, "height": 48},
    "camera": {"type": "perspective", "position": [0, 3, 0], "look_at": [0, 0, 0], "up": [0, 0, 1], "fov_y": 40},
    "render": {"mode": "path", "spp": 64, "max_depth": 1, "seed": 0, "light_sampling": "light"},
    "materials": {
      "floor": {"type": "diffuse", "albedo": [0.7, 0.7, 0.7]},
      "light": {"type": "diffuse", "albedo": [0, 0, 0], "emission": [40, 40, 40]}
    },
    "shapes": [
      {"type": "mesh", "material": "floor", "positions": [-4, 0, -4, 4, 0, -4, 4, 0, 4, -4, 0, 4], "indices": [0, 1, 2, 0, 2, 3]},
      {"type": "sphere", "material": "light", "center": [1.75, 2, 0], "radius": 0.25}
    ]
  })", ParseOptions{});
  return s;
}

// The case where the former estimate from the sums of squares (i.i.d. s^2 / n, still printed as the
// "i.i.d. estimate") fails: with Sobol samples it measured the error 16x too high here (0.00439 against a
// true 0.000267 at 64 spp; 8x outside the 0.5-2 band), so a target_error job ran 24x longer than needed
// (docs/accuracy.md). The octave-split estimate (0.000422, 1.6x) must stay within 0.5-2x with both samplers.
TEST_CASE("error estimate honesty on a smooth direct-light scene", "[accuracy][honesty]") {
  SECTION("sobol") {
    const HonestyResult r = checkHonesty({"direct_light", 64, 2048}, directLightScene());
    // The i.i.d. estimate it replaces is far off: this case tells the two apart.
    CHECK(r.iid / r.truth > 4.0);
  }
  SECTION("independent") {
    const HonestyResult r = checkHonesty({"direct_light", 64, 2048, SamplerType::Independent}, directLightScene());
    CHECK(r.iid / r.truth == Approx(1.0).margin(0.5));
  }
}

TEST_CASE("target_error ends the job within one pass of being met", "[accuracy][stop]") {
  SceneDesc s = exampleScene("cornell", 32);
  s.render.spp = 1 << 20;  // never the binding condition
  const double target = 0.05;
  s.render.target_error = target;
  PassLog log;
  const Rendered r = renderScene(s, logger(log));
  REQUIRE(r.report.stop_reason == "target_error");
  REQUIRE(log.passes.size() >= 2);
  const PassReport& last = log.passes.back();
  const PassReport& prev = log.passes[log.passes.size() - 2];
  INFO("previous pass error " << prev.error << ", last " << last.error << " at " << last.spp << " spp");
  CHECK(last.error <= target);
  CHECK(prev.error > target);  // it did not run past a pass that already met the target
  // The last pass was sized to land near the target: no more than a doubling of spp past it
  // (error ~ spp^-1/2, so not below target / sqrt(2) by more than the estimate's own noise).
  CHECK(last.error >= 0.6 * target);
  CHECK(last.spp <= 2 * prev.spp);
}

TEST_CASE("seconds ends the job within one pass of being met", "[accuracy][stop]") {
  SceneDesc s = exampleScene("cornell", 32);
  s.render.spp = 1 << 20;
  const double budget = 1.0;
  s.render.seconds = budget;
  PassLog log;
  const Rendered r = renderScene(s, logger(log));
  REQUIRE(r.report.stop_reason == "seconds");
  REQUIRE(log.passes.size() >= 2);
  const PassReport& last = log.passes.back();
  const PassReport& prev = log.passes[log.passes.size() - 2];
  const double lastPass = last.seconds - prev.seconds;
  INFO("previous pass ends at " << prev.seconds << " s, last at " << last.seconds << " s");
  CHECK(prev.seconds < budget);
  CHECK(last.seconds >= budget);
  // The overshoot is part of the last pass, and the scheduler sizes that pass to the remaining time:
  // at most a quarter of the budget late (plus scheduling slack on a shared machine).
  CHECK(last.seconds - budget <= lastPass);
  CHECK(last.seconds - budget <= 0.25 * budget + 0.1);
}

namespace {

// The ETA reported by the pass closest to 25 % of the job's wall time, as a predicted finish time.
struct EtaCheck {
  double at = 0, predictedFinish = 0, actual = 0;
};

EtaCheck etaAtQuarter(const PassLog& log) {
  EtaCheck e;
  e.actual = log.passes.back().seconds;
  double best = 1e300;
  for (std::size_t i = 0; i + 1 < log.passes.size(); ++i) {
    if (!(log.eta[i] >= 0)) continue;
    const double d = std::fabs(log.passes[i].seconds - 0.25 * e.actual);
    if (d < best) best = d, e.at = log.passes[i].seconds, e.predictedFinish = e.at + log.eta[i];
  }
  return e;
}

}  // namespace

TEST_CASE("eta_seconds at 25 % of a job predicts its finish within 30 %", "[accuracy][eta]") {
  SECTION("spp") {
    SceneDesc s = exampleScene("cornell", 32);
    s.render.spp = 1024;
    PassLog log;
    const Rendered r = renderScene(s, logger(log));
    REQUIRE(r.report.stop_reason == "spp");
    const EtaCheck e = etaAtQuarter(log);
    std::printf("eta spp: at %.2f s predicted finish %.2f s, actual %.2f s\n", e.at, e.predictedFinish, e.actual);
    INFO("prediction at " << e.at << " s: finish at " << e.predictedFinish << " s; actual " << e.actual << " s");
    REQUIRE(e.at > 0);
    CHECK(e.at >= 0.15 * e.actual);
    CHECK(e.at <= 0.4 * e.actual);
    CHECK(e.predictedFinish == Approx(e.actual).epsilon(0.3));
  }
  SECTION("target_error") {
    SceneDesc s = exampleScene("cornell", 32);
    s.render.spp = 1 << 20;
    s.render.target_error = 0.014;
    PassLog log;
    const Rendered r = renderScene(s, logger(log));
    REQUIRE(r.report.stop_reason == "target_error");
    const EtaCheck e = etaAtQuarter(log);
    std::printf("eta target_error: at %.2f s predicted finish %.2f s, actual %.2f s\n", e.at, e.predictedFinish,
                e.actual);
    INFO("prediction at " << e.at << " s: finish at " << e.predictedFinish << " s; actual " << e.actual << " s");
    REQUIRE(e.at > 0);
    CHECK(e.at >= 0.15 * e.actual);
    CHECK(e.at <= 0.4 * e.actual);
    CHECK(e.predictedFinish == Approx(e.actual).epsilon(0.3));
  }
}

TEST_CASE("progress under target_error is the fraction of log-error reduction achieved", "[accuracy][progress]") {
  SceneDesc s = exampleScene("cornell", 32);
  s.render.spp = 1 << 20;  // spp done out of this maximum would stay near 0
  const double target = 0.04;
  s.render.target_error = target;
  PassLog log;
  const Rendered r = renderScene(s, logger(log));
  REQUIRE(r.report.stop_reason == "target_error");
  REQUIRE(log.passes.size() >= 4);
  // The first pass (1 spp) has no variance estimate (infinite error); log progress counts from the first
  // finite one.
  std::size_t begin = 0;
  while (begin < log.passes.size() && !std::isfinite(log.passes[begin].error)) ++begin;
  REQUIRE(begin + 3 < log.passes.size());
  const double first = log.passes[begin].error;
  for (std::size_t i = begin; i < log.passes.size(); ++i) {
    INFO("pass " << i << ": spp " << log.passes[i].spp << " error " << log.passes[i].error << " progress "
                 << log.progress[i]);
    if (i > begin) CHECK(log.progress[i] >= log.progress[i - 1]);  // monotone from the first pass
    CHECK(log.progress[i] >= 0.0);
    CHECK(log.progress[i] <= 1.0);
    if (i + 1 < log.passes.size()) {
      // Mid-job: the log-error fraction, against the first estimate (noise in the estimate aside).
      const double expected = std::clamp(std::log(first / log.passes[i].error) / std::log(first / target), 0.0, 1.0);
      CHECK(log.progress[i] == Approx(expected).margin(0.05));
    }
  }
  CHECK(log.progress.back() == 1.0);
  CHECK(r.report.progress == 1.0);
  // Half-way in log error is well past half-way in spp terms of the maximum: not spp / max.
  CHECK(log.progress[log.progress.size() / 2] > 0.1);
}

// Not part of CI (hidden tag): the estimate against the true error over a range of spp, for docs/accuracy.md.
// Run: test_accuracy "[.sweep]"
TEST_CASE("error estimate honesty sweep over spp", "[.sweep]") {
  for (const char* name : {"cornell", "obj_demo"})
    for (const SamplerType t : {SamplerType::Sobol, SamplerType::Independent})
      for (const int spp : {8, 16, 32, 64, 128}) checkHonesty({name, spp, 1024, t});
}
