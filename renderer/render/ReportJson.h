#pragma once
// The --stats document (CONTRACT §4) of a RenderReport, shared by the CLI and the server. Kept out of
// Render.h so that nlohmann/json is compiled only where it is used.
#include <nlohmann/json_fwd.hpp>

#include "renderer/render/Render.h"

namespace lucent {

// {"mode", "spp", "seconds", "setup_seconds", "passes": [{"spp", "seconds", "error"}],
//  "plan": {"effects": [...], "skipped": [{"effect", "reason"}], "mode_reason"?},
//  "counters": {every Counters name}, "stop_reason", "target_spp",
//  "accel": {"build_seconds", "bytes"} (extension: the BVH of trace modes),
//  "warnings": [{"pointer", "message"}] (extension: what an imported file had that was ignored),
//  "adaptive"?: {"threshold", "min_spp", "mean_spp", "converged"} (extension: render.adaptive; every
//  pass then also has "mean_spp" and "converged")}
// A non-finite error (no estimate yet) is written as null.
nlohmann::json reportToJson(const RenderReport& report);
nlohmann::json adaptiveToJson(const RenderReport::Adaptive& adaptive);
nlohmann::json planToJson(const Plan& plan);
nlohmann::json countersToJson(const Counters& counters);
nlohmann::json warningsToJson(const std::vector<SceneWarning>& warnings);
std::string_view renderModeString(RenderMode mode);

}  // namespace lucent
