// The one Catch2 main of every test executable (compiled once, not once per executable: Catch2's
// runner is its slowest translation unit).
#define CATCH_CONFIG_RUNNER
#include <catch2/catch.hpp>

#include <csignal>

int main(int argc, char** argv) {
  // Tests that talk to servers write to sockets the server may close on purpose (the abuse tests do):
  // that must be an EPIPE error to assert on, not the death of the test process.
  std::signal(SIGPIPE, SIG_IGN);
  return Catch::Session().run(argc, argv);
}
