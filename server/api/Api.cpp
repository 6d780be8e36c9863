#include "server/api/Api.h"

#include <chrono>
#include <cstdio>
#include <nlohmann/json.hpp>

namespace lucent::server {

std::string_view stateName(JobState s) {
  switch (s) {
    case JobState::Queued: return "queued";
    case JobState::Running: return "running";
    case JobState::Done: return "done";
    case JobState::Failed: return "failed";
    case JobState::Cancelled: return "cancelled";
  }
  return "unknown";
}

std::optional<JobState> parseState(std::string_view name) {
  for (JobState s : {JobState::Queued, JobState::Running, JobState::Done, JobState::Failed, JobState::Cancelled})
    if (stateName(s) == name) return s;
  return std::nullopt;
}

std::string errorEnvelope(std::string_view code, std::string_view message,
                          const std::optional<std::string>& pointer, const std::vector<std::string>& missing) {
  nlohmann::json inner = {{"code", code}, {"message", message}};
  if (pointer) inner["pointer"] = *pointer;
  if (!missing.empty()) inner["missing"] = missing;
  // `replace` so that bytes from a broken document quoted in a message never make dump() throw.
  return nlohmann::json{{"error", inner}}.dump(-1, ' ', false, nlohmann::json::error_handler_t::replace);
}

int jsonNestingDepth(std::string_view text, int limit) {
  int depth = 0, deepest = 0;
  bool inString = false, escaped = false;
  for (char c : text) {
    if (inString) {
      if (escaped) escaped = false;
      else if (c == '\\') escaped = true;
      else if (c == '"') inString = false;
      continue;
    }
    switch (c) {
      case '"': inString = true; break;
      case '[':
      case '{':
        if (++depth > deepest) {
          deepest = depth;
          if (deepest > limit) return limit + 1;
        }
        break;
      case ']':
      case '}':
        if (depth > 0) --depth;
        break;
      default: break;
    }
  }
  return deepest;
}

std::optional<LogLevel> parseLogLevel(std::string_view name) {
  if (name == "debug") return LogLevel::Debug;
  if (name == "info") return LogLevel::Info;
  if (name == "warn") return LogLevel::Warn;
  if (name == "error") return LogLevel::Error;
  if (name == "off") return LogLevel::Off;
  return std::nullopt;
}

void Logger::log(LogLevel level, std::string_view event, const std::vector<Field>& fields,
                 const std::vector<Number>& numbers) {
  if (!enabled(level)) return;
  static constexpr const char* names[] = {"debug", "info", "warn", "error", "off"};
  nlohmann::json line;
  line["ts"] = unixNow();
  line["level"] = names[static_cast<int>(level)];
  line["event"] = event;
  for (const auto& [k, v] : fields) line[k] = v;
  for (const auto& [k, v] : numbers) {
    // Counts and statuses print as integers; measurements keep their fraction.
    if (v == static_cast<double>(static_cast<long long>(v)) && v > -1e15 && v < 1e15) line[k] = static_cast<long long>(v);
    else line[k] = v;
  }
  std::string text = line.dump(-1, ' ', false, nlohmann::json::error_handler_t::replace);
  std::lock_guard lock(mutex_);
  std::fprintf(stderr, "%s\n", text.c_str());
  std::fflush(stderr);
}

double unixNow() {
  using namespace std::chrono;
  return duration<double>(system_clock::now().time_since_epoch()).count();
}

}  // namespace lucent::server
