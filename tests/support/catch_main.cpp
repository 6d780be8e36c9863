// The one Catch2 main of every test executable (compiled once, not once per executable: Catch2's
// runner is its slowest translation unit). test_server keeps its own runner (tests/server/main_test.cpp).
#define CATCH_CONFIG_MAIN
#include <catch2/catch.hpp>
