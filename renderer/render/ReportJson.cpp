#include "renderer/render/ReportJson.h"

#include "renderer/core/Utf8.h"

#include <nlohmann/json.hpp>

#include <cmath>
#include <string>

namespace lucent {

namespace {
nlohmann::json number(double v) { return std::isfinite(v) ? nlohmann::json(v) : nlohmann::json(nullptr); }
}  // namespace

std::string_view renderModeString(RenderMode mode) {
  switch (mode) {
    case RenderMode::Path: return "path";
    case RenderMode::Whitted: return "whitted";
    case RenderMode::Raster: return "raster";
    case RenderMode::Auto: return "auto";
  }
  return "path";
}

nlohmann::json planToJson(const Plan& plan) {
  nlohmann::json effects = nlohmann::json::array(), skipped = nlohmann::json::array();
  for (Effect e : plan.effects()) effects.push_back(std::string(effectName(e)));
  for (const Plan::Skip& s : plan.skipped) skipped.push_back({{"effect", std::string(effectName(s.effect))}, {"reason", s.reason}});
  nlohmann::json j = {{"effects", effects}, {"skipped", skipped}};
  if (!plan.mode_reason.empty()) j["mode_reason"] = plan.mode_reason;
  return j;
}

nlohmann::json countersToJson(const Counters& counters) {
  nlohmann::json j = nlohmann::json::object();
  for (int i = 0; i < Counters::kCount; ++i) j[std::string(Counters::name(i))] = counters.v[i];
  return j;
}

nlohmann::json warningsToJson(const std::vector<SceneWarning>& warnings) {
  nlohmann::json a = nlohmann::json::array();
  // Valid UTF-8 however the warning was made (nlohmann's dump throws on anything else).
  for (const SceneWarning& w : warnings) a.push_back({{"pointer", validUtf8(w.pointer)}, {"message", validUtf8(w.message)}});
  return a;
}

nlohmann::json reportToJson(const RenderReport& report) {
  nlohmann::json passes = nlohmann::json::array();
  for (const PassReport& p : report.passes)
    passes.push_back({{"spp", p.spp}, {"seconds", p.seconds}, {"error", number(p.error)}});
  return {{"mode", std::string(renderModeString(report.mode))},
          {"spp", report.spp},
          {"target_spp", report.target_spp},
          {"seconds", report.seconds},
          {"setup_seconds", report.setup_seconds},
          {"stop_reason", report.stop_reason},
          {"passes", passes},
          {"plan", planToJson(report.plan)},
          {"counters", countersToJson(report.counters)},
          {"accel", {{"build_seconds", report.accel_build_seconds}, {"bytes", report.accel_bytes}}},
          {"warnings", warningsToJson(report.warnings)}};
}

}  // namespace lucent
