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
  if (width > 0) j["film"] = {{"width", width}, {"height", height}};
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
  return j.dump(-1, ' ', false, json::error_handler_t::replace);
}

std::string convergenceJson(const std::vector<PassReport>& passes) {
  json a = json::array();
  for (const auto& p : passes) a.push_back({{"spp", p.spp}, {"seconds", number(p.seconds)}, {"error", number(p.error)}});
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
    out.push_back(r);
  }
  return out;
}

}  // namespace lucent::server
