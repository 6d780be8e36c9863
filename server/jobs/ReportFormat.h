#pragma once
// The JSON the API shows for a render in progress or finished (the status document's "progress",
// "error_estimate", "plan", "counters", and the convergence series). Text out, so headers stay light.
#include <string>
#include <vector>

#include "renderer/render/Render.h"

namespace lucent::server {

// {"mode", "film": {"width", "height"}?, "progress": {"spp", "target_spp", "seconds", "eta_seconds",
//  "fraction"}, "error_estimate", "setup_seconds", "stop_reason"?, "plan": {"effects", "skipped"},
//  "counters": {...}}. `film` is written when width > 0 (the job list shows each job's size).
std::string reportJson(const RenderReport& report, int width = 0, int height = 0);
// The report of a job before its first pass: target from the scene, plan computed at submission.
std::string initialReportJson(const SceneDesc& scene, const Plan& plan);
// [{"spp", "seconds", "error"}, ...]
std::string convergenceJson(const std::vector<PassReport>& passes);
std::vector<PassReport> parseConvergence(const std::string& json);  // [] on anything malformed
std::uint64_t targetSpp(const SceneDesc& scene);

}  // namespace lucent::server
