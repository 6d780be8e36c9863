#include "server/jobs/ReportFormat.h"

#include <cmath>
#include <nlohmann/json.hpp>

#include "renderer/render/ReportJson.h"
#include "renderer/scene/SceneParser.h"

namespace lucent::server {
using nlohmann::json;

namespace {
json planJson(const Plan& plan) {
  json effects = json::array(), skipped = json::array();
  for (Effect e : plan.effects()) effects.push_back(std::string(effectName(e)));
  for (const auto& s : plan.skipped)
    skipped.push_back({{"effect", std::string(effectName(s.effect))}, {"reason", s.reason}});
  json j = {{"effects", effects}, {"skipped", skipped}, {"mode", std::string(renderModeName(plan.mode))}};
  if (!plan.mode_reason.empty()) j["mode_reason"] = plan.mode_reason;
  if (plan.denoise.requested) {
    j["denoise"] = {{"enabled", plan.denoise.enabled}};
    if (!plan.denoise.reason.empty()) j["denoise"]["reason"] = plan.denoise.reason;
  }
  return j;
}
// JSON has no NaN/Inf: an unknown value is null rather than a made-up number.
json number(double v) { return std::isfinite(v) ? json(v) : json(nullptr); }
}  // namespace

std::uint64_t targetSpp(const SceneDesc& scene) { return static_cast<std::uint64_t>(std::max(scene.render.spp, 0)); }

std::string reportJson(const RenderReport& r, int width, int height) {
  json counters = json::object();
  for (int i = 0; i < Counters::kCount; ++i) counters[std::string(Counters::name(i))] = r.counters.v[i];
  double err = r.passes.empty() ? std::nan("") : r.passes.back().error;
  json j = {{"mode", std::string(renderModeName(r.mode))},
            {"progress",
             {{"spp", r.spp},
              {"target_spp", r.target_spp},
              {"seconds", number(r.seconds)},
              {"eta_seconds", r.eta_seconds < 0 ? json(nullptr) : number(r.eta_seconds)},
              {"fraction", number(r.progress)}}},
            {"error_estimate", number(err)},
            {"setup_seconds", number(r.setup_seconds)},
            {"plan", planJson(r.plan)},
            {"counters", counters}};
  if (!r.stop_reason.empty()) j["stop_reason"] = r.stop_reason;
  if (r.adaptive) {
    j["progress"]["mean_spp"] = number(r.adaptive->stats.mean_spp);
    j["progress"]["converged"] = number(r.adaptive->stats.converged);
    j["adaptive"] = adaptiveToJson(*r.adaptive);
  }
  if (width > 0) j["film"] = {{"width", width}, {"height", height}};
  if (r.plan.denoise.enabled) {
    // The latest denoised image's estimate: the final one when there is one, else the last preview's.
    double denoised = r.denoised_error;
    std::uint64_t at = denoised >= 0 ? r.spp : 0;
    if (denoised < 0)
      for (auto it = r.passes.rbegin(); it != r.passes.rend(); ++it)
        if (it->denoised_error >= 0) {
          denoised = it->denoised_error, at = it->spp;
          break;
        }
    j["denoised_error_estimate"] = denoised >= 0 ? number(denoised) : json(nullptr);
    j["denoise"] = {{"seconds", number(r.denoise_seconds)}, {"spp", at}, {"final", r.denoised_error >= 0}};
  }
  j["warnings"] = warningsToJson(r.warnings);
  return j.dump(-1, ' ', false, json::error_handler_t::replace);
}

std::string initialReportJson(const SceneDesc& scene, const Plan& plan) {
  json j = {{"mode", std::string(renderModeName(plan.mode))},
            {"progress", {{"spp", 0}, {"target_spp", targetSpp(scene)}, {"seconds", 0}, {"eta_seconds", nullptr},
                          {"fraction", 0}}},
            {"film", {{"width", scene.film.width}, {"height", scene.film.height}}},
            {"error_estimate", nullptr},
            {"plan", planJson(plan)},
            {"counters", json::object()},
            {"warnings", warningsToJson(scene.warnings)}};
  if (scene.render.adaptive && plan.mode != RenderMode::Raster) {
    const AdaptiveSampling a(*scene.render.adaptive);
    j["progress"]["mean_spp"] = 0;
    j["progress"]["converged"] = 0;
    j["adaptive"] = adaptiveToJson(RenderReport::Adaptive{a.threshold(), a.minSpp(), {}});
  }
  return j.dump(-1, ' ', false, json::error_handler_t::replace);
}

std::string convergenceJson(const std::vector<PassReport>& passes) {
  json a = json::array();
  for (const auto& p : passes) {
    json e = {{"spp", p.spp}, {"seconds", number(p.seconds)}, {"error", number(p.error)}};
    if (p.adaptive) e["mean_spp"] = number(p.adaptive->mean_spp), e["converged"] = number(p.adaptive->converged);
    if (p.denoised_error >= 0) {
      e["denoised_error"] = number(p.denoised_error);
      e["denoiser"] = p.denoised_final ? "final" : "preview";
    }
    a.push_back(std::move(e));
  }
  return a.dump();
}

std::vector<PassReport> parseConvergence(const std::string& text) {
  std::vector<PassReport> out;
  json a = json::parse(text, nullptr, false);
  if (!a.is_array()) return out;
  for (const auto& p : a) {
    if (!p.is_object()) return {};
    PassReport r;
    r.spp = p.value("spp", std::uint64_t(0));
    r.seconds = p.contains("seconds") && p["seconds"].is_number() ? p["seconds"].get<double>() : 0.0;
    r.error = p.contains("error") && p["error"].is_number() ? p["error"].get<double>() : std::nan("");
    if (p.contains("mean_spp") && p["mean_spp"].is_number() && p.contains("converged") && p["converged"].is_number())
      r.adaptive = AdaptiveStats{p["mean_spp"].get<double>(), p["converged"].get<double>()};
    if (p.contains("denoised_error")) {
      r.denoised_error = p["denoised_error"].is_number() ? p["denoised_error"].get<double>() : std::nan("");
      r.denoised_final = p.value("denoiser", std::string()) == "final";
    }
    out.push_back(r);
  }
  return out;
}

}  // namespace lucent::server
