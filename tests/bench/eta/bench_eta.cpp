// Honest ETA (issue 29 §4): renders target_error jobs (several scenes and sizes, both samplers), records
// every pass (spp, seconds, error estimate, the ETA the job reported), and compares the finish predicted
// at a quarter of the job's wall time with the actual finish. The recorded passes are also replayed
// through the issue-15 model (the one before this change), so both models are judged on the same jobs
// in one run.
//
//   build/bin/bench_eta [--quick] [--threads N] [--out docs/accuracy.md] [--csv passes.csv]
//
// --out replaces the block between "<!-- eta:begin -->" and "<!-- eta:end -->" in that file (appends it
// when absent). --csv writes every pass of every job, for replaying other models offline.
#include <algorithm>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <iterator>
#include <optional>
#include <sstream>
#include <string>
#include <vector>

#include "renderer/render/Eta.h"
#include "tests/accuracy/AccuracyHarness.h"

using namespace lucent;
using namespace lucent::accuracy;
namespace fs = std::filesystem;

namespace {

struct Job {
  const char* scene;
  int size;
  SamplerType sampler;
  double target;
};

struct Recorded {
  Job job;
  std::vector<PassReport> passes;
  std::vector<double> eta;  // reported after each pass (-1: unknown)
  std::string stop;
};

// The issue-15 model, kept here as the baseline: the exponent of the last six passes' log-error against
// log-seconds fit, clamped to [0.55, 1], to the continuous spp where the error meets the target.
std::optional<double> issue15Eta(const std::vector<PassReport>& passes, double target, double secondsPerSpp) {
  const PassReport& last = passes.back();
  if (!std::isfinite(last.error)) return std::nullopt;
  if (last.error <= target) return 0.0;
  double sx = 0, sy = 0, sxx = 0, sxy = 0;
  int n = 0;
  for (std::size_t i = passes.size() > 6 ? passes.size() - 6 : 0; i < passes.size(); ++i) {
    const PassReport& p = passes[i];
    if (!(p.error > 0) || !std::isfinite(p.error) || !(p.seconds > 0) || p.spp < 2) continue;
    const double x = std::log(p.seconds), y = std::log(p.error);
    sx += x, sy += y, sxx += x * x, sxy += x * y;
    ++n;
  }
  if (n < 2) return std::nullopt;
  const double d = n * sxx - sx * sx;
  if (!(std::fabs(d) > 1e-12)) return std::nullopt;
  const double slope = (n * sxy - sx * sy) / d;
  if (!(slope < -0.05)) return std::nullopt;
  const double exponent = std::clamp(-slope, 0.55, 1.0);
  const double sppTarget = static_cast<double>(last.spp) * std::pow(last.error / target, 1.0 / exponent);
  return std::max(0.0, (sppTarget - static_cast<double>(last.spp)) * secondsPerSpp);
}

// The pass closest to 25 % of the job's wall time among those with a prediction (the honesty test's
// rule); -1 when none.
int quarterPass(const Recorded& r) {
  const double actual = r.passes.back().seconds;
  int best = -1;
  double bestD = 1e300;
  for (std::size_t i = 0; i + 1 < r.passes.size(); ++i) {
    if (!(r.eta[i] >= 0)) continue;
    const double d = std::fabs(r.passes[i].seconds - 0.25 * actual);
    if (d < bestD) bestD = d, best = static_cast<int>(i);
  }
  return best;
}

// The rate issue 15 gave its model: the job's whole-run rate (this build gives the recent one).
double wholeRate(const std::vector<PassReport>& p) { return p.back().seconds / static_cast<double>(p.back().spp); }

// The final spp a model predicts after pass i (NaN when it makes none): the part of the prediction that
// does not depend on the machine's speed, so it is the same on every run of the same job.
template <class Model>
double predictedSpp(const Recorded& r, int i, Model model) {
  std::vector<PassReport> prefix(r.passes.begin(), r.passes.begin() + i + 1);
  const PassReport& p = prefix.back();
  const std::optional<double> eta = model(prefix, r.job.target, 1.0);
  return eta ? static_cast<double>(p.spp) + *eta : std::nan("");
}

// The same as a finish time at the job's measured rate up to pass i.
template <class Model, class Rate>
double predictedFinish(const Recorded& r, int i, Model model, Rate rateOf) {
  const std::vector<PassReport> prefix(r.passes.begin(), r.passes.begin() + i + 1);
  const PassReport& p = prefix.back();
  const double rate = rateOf(prefix);
  return p.seconds + (predictedSpp(r, i, model) - static_cast<double>(p.spp)) * rate;
}


const char* samplerLabel(SamplerType t) { return t == SamplerType::Sobol ? "sobol" : "independent"; }

struct Stats {
  double sumAbs = 0, sum = 0, max = 0;
  int n = 0;
  void add(double e) {
    if (!std::isfinite(e)) return;
    sumAbs += std::fabs(e), sum += e, max = std::max(max, std::fabs(e));
    ++n;
  }
};

}  // namespace

int main(int argc, char** argv) {
  bool quick = false;
  int threads = 0;
  std::uint64_t seed = 0;
  std::string out, csv;
  std::string command = "build/bin/bench_eta";
  for (int i = 1; i < argc; ++i) {
    const std::string a = argv[i];
    const auto value = [&]() -> std::string {
      if (i + 1 >= argc) {
        std::fprintf(stderr, "error: %s needs a value\n", a.c_str());
        std::exit(2);
      }
      return argv[++i];
    };
    if (a == "--quick") quick = true;
    else if (a == "--threads") threads = std::atoi(value().c_str());
    else if (a == "--seed") seed = std::strtoull(value().c_str(), nullptr, 10);
    else if (a == "--out") out = value();
    else if (a == "--csv") csv = value();
    else {
      std::fprintf(stderr, "usage: bench_eta [--quick] [--threads N] [--seed N] [--out FILE.md] [--csv FILE]\n");
      return 2;
    }
    if (a == "--quick") command += " --quick";
    if (a == "--threads") command += " --threads " + std::to_string(threads);
    if (a == "--seed") command += " --seed " + std::to_string(seed);
  }

  const SamplerType S = SamplerType::Sobol, I = SamplerType::Independent;
  std::vector<Job> jobs = {
      {"cornell", 32, S, 0.014},     {"cornell", 32, I, 0.014},     {"cornell", 64, S, 0.02},
      {"cornell", 64, I, 0.02},      {"cornell", 128, S, 0.03},     {"cornell", 128, I, 0.03},
      {"materials", 64, S, 0.03},    {"materials", 64, I, 0.03},    {"materials", 128, S, 0.05},
      {"materials", 128, I, 0.05},   {"textured", 64, S, 0.015},    {"textured", 64, I, 0.015},
      {"obj_demo", 64, S, 0.015},    {"obj_demo", 64, I, 0.015},
  };
  if (quick) jobs = {{"cornell", 16, S, 0.05}, {"cornell", 16, I, 0.05}};

  std::vector<Recorded> recorded;
  for (const Job& job : jobs) {
    SceneDesc s = exampleScene(job.scene, job.size);
    s.render.sampler = job.sampler;
    s.render.spp = 1 << 20;
    s.render.target_error = job.target;
    s.render.threads = threads;
    if (seed) s.render.seed = seed;
    Recorded r;
    r.job = job;
    const Rendered done = renderScene(s, [&r](const Film&, const RenderReport& rep) {
      r.passes.push_back(rep.passes.back());
      r.eta.push_back(rep.eta_seconds);
    });
    r.stop = done.report.stop_reason;
    std::printf("%-9s %4d %-11s target %.3f: %s at %llu spp, %.2f s, %zu passes\n", job.scene, job.size,
                samplerLabel(job.sampler), job.target, r.stop.c_str(),
                static_cast<unsigned long long>(r.passes.back().spp), r.passes.back().seconds, r.passes.size());
    std::fflush(stdout);
    recorded.push_back(std::move(r));
  }

  if (!csv.empty()) {
    std::ofstream f(csv);
    f << "scene,size,sampler,target,pass,spp,seconds,error,eta\n";
    for (const Recorded& r : recorded)
      for (std::size_t i = 0; i < r.passes.size(); ++i)
        f << r.job.scene << ',' << r.job.size << ',' << samplerLabel(r.job.sampler) << ',' << r.job.target << ','
          << i << ',' << r.passes[i].spp << ',' << r.passes[i].seconds << ',' << r.passes[i].error << ','
          << r.eta[i] << '\n';
  }

  std::ostringstream md;
  md << "| scene | film | sampler | target | finish (spp, s) | at 25 % (spp, s) | finish time: reported | "
        "issue-15 model | final spp: this model | issue-15 model |\n"
     << "|---|---|---|---|---|---|---|---|---|---|\n";
  Stats reported, old, sppNew, sppOld;
  char line[512];
  for (const Recorded& r : recorded) {
    const int q = quarterPass(r);
    const double actual = r.passes.back().seconds, actualSpp = static_cast<double>(r.passes.back().spp);
    if (r.stop != "target_error" || q < 0) {
      std::snprintf(line, sizeof line, "| %s | %d² | %s | %.3f | %s | no prediction | | | | |\n", r.job.scene,
                    r.job.size, samplerLabel(r.job.sampler), r.job.target, r.stop.c_str());
      md << line;
      continue;
    }
    const PassReport& p = r.passes[q];
    const double rep = (p.seconds + r.eta[q]) / actual - 1;
    const double was = predictedFinish(r, q, issue15Eta, wholeRate) / actual - 1;
    const double sn = predictedSpp(r, q, targetErrorEta) / actualSpp - 1;
    const double so = predictedSpp(r, q, issue15Eta) / actualSpp - 1;
    reported.add(rep), old.add(was), sppNew.add(sn), sppOld.add(so);
    std::snprintf(line, sizeof line,
                  "| %s | %d² | %s | %.3f | %llu, %.2f | %llu, %.2f | %+.0f %% | %+.0f %% | %+.0f %% | %+.0f %% |\n",
                  r.job.scene, r.job.size, samplerLabel(r.job.sampler), r.job.target,
                  static_cast<unsigned long long>(r.passes.back().spp), actual,
                  static_cast<unsigned long long>(p.spp), p.seconds, 100 * rep, 100 * was, 100 * sn, 100 * so);
    md << line;
  }
  const auto summary = [&](const char* name, const Stats& s) {
    std::snprintf(line, sizeof line, "| %s | **%.1f %%** | %+.1f %% | %.0f %% | %d |\n", name,
                  s.n ? 100 * s.sumAbs / s.n : 0.0, s.n ? 100 * s.sum / s.n : 0.0, 100 * s.max, s.n);
    return std::string(line);
  };
  std::string table = md.str();
  std::string text = table +
                     "\n| at 25 % of the job | mean absolute error | mean | max | jobs |\n|---|---|---|---|---|\n" +
                     summary("finish time, reported (this build)", reported) +
                     summary("finish time, issue-15 model (replayed)", old) + summary("final spp, this model", sppNew) +
                     summary("final spp, issue-15 model (replayed)", sppOld);
  std::printf("\n%s\n", text.c_str());

  if (!out.empty()) {
    const std::string begin = "<!-- eta:begin -->", end = "<!-- eta:end -->";
    std::string doc;
    if (std::ifstream f(out); f) doc.assign(std::istreambuf_iterator<char>(f), std::istreambuf_iterator<char>());
    std::string block = begin + "\n## ETA of target_error jobs (issue 29 §4)\n\n" +
                        "The finish each job predicts (`eta_seconds` after the pass closest to a quarter of its wall " +
                        "time, plus that time) against its actual finish: + is late, − early. Generated by `" + command +
                        " --out docs/accuracy.md`; the job list is in tests/bench/eta/bench_eta.cpp. Wall times on a " +
                        "shared machine: the per-spp rate is measured in each job, so load that changes during a job " +
                        "moves these figures.\n\n" + text + end;
    const auto a = doc.find(begin), b = doc.find(end);
    if (a != std::string::npos && b != std::string::npos && b > a) doc.replace(a, b + end.size() - a, block);
    else doc += (doc.empty() || doc.back() == '\n' ? "\n" : "\n\n") + block + "\n";
    if (fs::path(out).has_parent_path()) fs::create_directories(fs::path(out).parent_path());
    std::ofstream(out) << doc;
  }
  return 0;
}
