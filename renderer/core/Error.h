#pragma once
// Typed errors. Nothing under renderer/ prints or exits: the CLI maps these to exit code 2 and
// `error: <pointer>: <message>`, the server to HTTP 400/413/422 with the same pointer.
#include <stdexcept>
#include <string>

namespace lucent {

// Anything that went wrong inside the renderer that is not the user's input.
class Error : public std::runtime_error {
public:
  using std::runtime_error::runtime_error;
};

// Bad user input. `pointer` is the RFC 6901 JSON pointer of the offending value ("" = document).
class SceneError : public Error {
public:
  enum class Kind {
    Invalid,    // parses but is not a valid scene (HTTP 422, CLI exit 2)
    Malformed,  // not JSON at all (HTTP 400, CLI exit 2)
    TooLarge,   // over a configured limit (HTTP 413, CLI exit 2)
  };
  SceneError(std::string pointer, const std::string& message, Kind kind = Kind::Invalid)
      : Error(message), pointer_(std::move(pointer)), kind_(kind) {}
  const std::string& pointer() const { return pointer_; }
  Kind kind() const { return kind_; }

private:
  std::string pointer_;
  Kind kind_;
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
