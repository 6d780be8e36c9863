#pragma once
// Typed errors. Nothing under renderer/ prints or exits: the CLI maps these to exit code 2 and
// `error: <pointer>: <message>`, the server to HTTP 400/413/422 with the same pointer.
#include <cerrno>
#include <stdexcept>
#include <string>
#include <vector>

#include "renderer/core/Utf8.h"

namespace lucent {

// Anything that went wrong inside the renderer that is not the user's input. Messages quote names from
// imported files, which may be any bytes: they are made valid UTF-8 here, so that every JSON document
// that carries one (statuses, events, records) can be written.
class Error : public std::runtime_error {
public:
  explicit Error(const std::string& message) : std::runtime_error(validUtf8(message)) {}
  explicit Error(const char* message) : Error(std::string(message)) {}
};

// Bad user input. `pointer` is the RFC 6901 JSON pointer of the offending value ("" = document).
class SceneError : public Error {
public:
  enum class Kind {
    Invalid,    // parses but is not a valid scene (HTTP 422, CLI exit 2)
    Malformed,  // not JSON at all (HTTP 400, CLI exit 2)
    TooLarge,   // over a configured limit (HTTP 413, CLI exit 2)
    // Files the scene's "assets" manifest names whose content (digest) is not stored where the scene
    // is parsed (HTTP 424 missing_assets with `missing()`, CLI exit 2).
    MissingAssets,
    // The job needs more memory than its budget (core/MemoryBudget.h): HTTP 422 over_memory_budget,
    // CLI exit 2. Its message names the estimate (or what was being loaded) and the budget.
    OverMemoryBudget,
  };
  SceneError(const std::string& pointer, const std::string& message, Kind kind = Kind::Invalid)
      : Error(message), pointer_(validUtf8(pointer)), kind_(kind) {}
  SceneError(const std::string& pointer, const std::string& message, std::vector<std::string> missing)
      : Error(message), pointer_(validUtf8(pointer)), kind_(Kind::MissingAssets), missing_(std::move(missing)) {
    for (std::string& m : missing_) m = validUtf8(m);
  }
  const std::string& pointer() const { return pointer_; }
  Kind kind() const { return kind_; }
  // MissingAssets: the manifest names (logical file names) whose blobs are absent, sorted.
  const std::vector<std::string>& missing() const { return missing_; }

private:
  std::string pointer_;
  Kind kind_;
  std::vector<std::string> missing_;
};

// A write to storage failed: a file system refused a write, fsync or rename (ENOSPC, EDQUOT, EIO, EROFS,
// ...). Not the input's fault: the server applies its storage policy to it (docs/api.md, "Storage
// failures"); the CLI reports it with exit code 1.
class IoError : public Error {
public:
  IoError(int error, const std::string& message) : Error(message), error_(error) {}
  int errorNumber() const { return error_; }  // errno of the failed call
  // The device or its quota is full (ENOSPC, EDQUOT), rather than failing (EIO and the rest).
  bool noSpace() const { return error_ == ENOSPC || error_ == EDQUOT; }

private:
  int error_;
};

// Cooperative cancellation surfaced as an exception where unwinding is the simplest exit.
class Cancelled : public Error {
public:
  Cancelled() : Error("cancelled") {}
};

}  // namespace lucent

// CHECK is always on (invariants whose failure would corrupt output); DCHECK only in debug builds.
#define LUCENT_CHECK(cond, msg)                                                         \
  do {                                                                                  \
    if (!(cond)) throw ::lucent::Error(std::string("internal check failed: ") + (msg)); \
  } while (0)
#ifndef NDEBUG
#define LUCENT_DCHECK(cond, msg) LUCENT_CHECK(cond, msg)
#else
#define LUCENT_DCHECK(cond, msg) \
  do {                           \
  } while (0)
#endif
