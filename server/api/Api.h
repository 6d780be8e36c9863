#pragma once
// Request/response vocabulary of the REST API (CONTRACT §5) shared by the queue, the HTTP layer and the
// workers: job states, the one error envelope and structured logging. nlohmann/json stays in the .cpp.
#include <cstdint>
#include <mutex>
#include <optional>
#include <stdexcept>
#include <string>
#include <string_view>
#include <utility>
#include <vector>

namespace lucent::server {

enum class JobState { Queued, Running, Done, Failed, Cancelled };

std::string_view stateName(JobState s);
std::optional<JobState> parseState(std::string_view name);
inline bool isTerminal(JobState s) {
  return s == JobState::Done || s == JobState::Failed || s == JobState::Cancelled;
}

// Every error the API answers with: {"error": {"code", "message", "pointer"?}} and an HTTP status.
// Thrown by handlers and mapped to a response in exactly one place (http/Routes.cpp).
class ApiError : public std::runtime_error {
public:
  ApiError(int status, std::string code, const std::string& message, std::optional<std::string> pointer = {})
      : std::runtime_error(message), status_(status), code_(std::move(code)), pointer_(std::move(pointer)) {}
  int status() const { return status_; }
  const std::string& code() const { return code_; }
  const std::optional<std::string>& pointer() const { return pointer_; }
  // Seconds for a Retry-After header (503), 0 = none.
  int retryAfter() const { return retry_after_; }
  ApiError& withRetryAfter(int seconds) {
    retry_after_ = seconds;
    return *this;
  }
  // 424 missing_assets: the manifest names whose blobs the server lacks (the envelope's "missing").
  const std::vector<std::string>& missing() const { return missing_; }
  ApiError& withMissing(std::vector<std::string> names) {
    missing_ = std::move(names);
    return *this;
  }

private:
  int status_;
  std::string code_;
  std::optional<std::string> pointer_;
  int retry_after_ = 0;
  std::vector<std::string> missing_;
};

// {"error": {"code", "message", "pointer"?, "missing"?}}; "missing" only when `missing` is not empty.
std::string errorEnvelope(std::string_view code, std::string_view message,
                          const std::optional<std::string>& pointer = {}, const std::vector<std::string>& missing = {});
inline std::string errorEnvelope(const ApiError& e) {
  return errorEnvelope(e.code(), e.what(), e.pointer(), e.missing());
}

// Deepest nesting of arrays/objects in a JSON text, scanning at most until `limit` is exceeded (then
// returns limit + 1). Linear, allocation-free: run before any parser so a 100k-deep document costs a scan.
int jsonNestingDepth(std::string_view text, int limit);

// One JSON object per line on stderr. Fields are escaped by the JSON encoder, so a request path can never
// forge a log line.
enum class LogLevel { Debug, Info, Warn, Error, Off };
std::optional<LogLevel> parseLogLevel(std::string_view name);

class Logger {
public:
  using Field = std::pair<std::string, std::string>;     // string values
  using Number = std::pair<std::string, double>;          // numeric values
  explicit Logger(LogLevel level = LogLevel::Info) : level_(level) {}
  bool enabled(LogLevel l) const { return l >= level_ && level_ != LogLevel::Off; }
  void log(LogLevel level, std::string_view event, const std::vector<Field>& fields,
           const std::vector<Number>& numbers = {});

private:
  LogLevel level_;
  std::mutex mutex_;
};

double unixNow();  // seconds since the epoch, wall clock

}  // namespace lucent::server
