#!/usr/bin/env bash
# CI step: a second build with AddressSanitizer + UndefinedBehaviorSanitizer (LUCENT_SANITIZE=ON,
# Debug with -O1 -g1: DCHECKs on, tests at a usable speed, line tables so reports name file:line) and
# the test suite under it. Any sanitizer report aborts the test that triggered it, so ctest fails.
# The build uses clang (deploy/deps.sh installs it) with LUCENT_FUZZ=ON, so the same tree also holds the
# libFuzzer targets that deploy/fuzz.sh runs next: one instrumented build instead of two. clang compiles
# this configuration about twice as fast as gcc (-O1 -g1 -fsanitize=address,undefined, measured per file:
# SceneParser.cpp 29 s against 57 s, Rasterizer.cpp 41 s against 88 s). SANITIZE_CXX=g++ builds with gcc
# (then without the fuzzers).
#
#   deploy/sanitize.sh            configure + build build-asan, run ctest under ASan+UBSan
#   BUILD_DIR=... JOBS=N CTEST_TIMEOUT=S SANITIZE_CXX=clang++|g++ deploy/sanitize.sh
#
# Excluded (and why):
#   - benchmarks (LUCENT_BENCH=OFF): they print timings, assert nothing, and timings under ASan mean nothing.
#   - the fuzzers' own ctest entries (label "fuzz"): deploy/fuzz.sh runs every fuzzer, bounded, right after.
#   - tests labelled "clients": the Python client, the Blender add-on and the page's drag-and-drop
#     (tests/python, tests/blender, browser_drop) test Python and JavaScript against lucentd; the blob
#     routes they call have their own C++ tests, which do run here.
#   - tests labelled "accuracy": convergence-rate measurements (error against time) that render many
#     passes at high spp; under ASan they take most of the CI budget and exercise the same kernels as
#     test_trace / test_render / test_stability, which do run here.
# Adapted: the server load test's RSS bound is wider under ASan (its quarantine keeps freed memory), and
# the Redis cluster test does not assert its speed-up (LUCENT_NO_SPEED_ASSERT: ASan timings mean nothing).
# Everything else — every test executable, the CLI, the server (HTTP, SQLite, restart, load), the Redis
# cluster processes and the browser preview — runs instrumented.
set -euo pipefail
cd "$(dirname "$0")/.."

BUILD_DIR=${BUILD_DIR:-build-asan}
JOBS=${JOBS:-$(nproc)}
CTEST_TIMEOUT=${CTEST_TIMEOUT:-900}
EXCLUDE=${SANITIZE_EXCLUDE:-'^$'}

start=$(date +%s)
# ccache: with -g it hashes the build folder too, so a clean clone never hit the cache; without that the
# objects are shared across clones (debug info may then name the folder of the first build).
export CCACHE_BASEDIR="${CCACHE_BASEDIR:-$PWD}" CCACHE_NOHASHDIR=1
SANITIZE_CXX=${SANITIZE_CXX:-$(command -v clang++ >/dev/null && echo clang++ || echo g++)}
if [[ $SANITIZE_CXX == clang++ ]]; then compilers=(-DCMAKE_C_COMPILER=clang -DCMAKE_CXX_COMPILER=clang++ -DLUCENT_FUZZ=ON)
else compilers=(-DCMAKE_C_COMPILER=gcc -DCMAKE_CXX_COMPILER=g++ -DLUCENT_FUZZ=OFF); fi
# A tree configured with the other compiler cannot switch in place (CMake would drop its cache midway).
if [[ -f $BUILD_DIR/CMakeCache.txt ]] && ! grep -q "^CMAKE_CXX_COMPILER:.*[/=]$SANITIZE_CXX\$" "$BUILD_DIR/CMakeCache.txt"; then
  echo "sanitize.sh: $BUILD_DIR was configured with another compiler; starting it afresh with $SANITIZE_CXX"
  rm -rf "$BUILD_DIR"
fi
cmake -S . -B "$BUILD_DIR" -G Ninja \
  -DCMAKE_BUILD_TYPE=Debug \
  -DCMAKE_CXX_FLAGS_DEBUG="-O1 -g1" \
  -DCMAKE_C_FLAGS_DEBUG="-O1 -g1" \
  "${compilers[@]}" \
  -DLUCENT_SANITIZE=ON -DLUCENT_TESTS=ON -DLUCENT_BENCH=OFF
# SANITIZE_TARGETS (space-separated) builds only those test executables: tests of executables not built
# are never discovered, and the script-driven tests that need the whole tree are excluded below.
if [[ -n "${SANITIZE_TARGETS:-}" ]]; then
  # shellcheck disable=SC2086
  cmake --build "$BUILD_DIR" -j"$JOBS" --target ${SANITIZE_TARGETS}
  EXCLUDE="${EXCLUDE}|^(browser_preview|redis_cluster_e2e|deploy_compose_matches_cluster_sh|python_client_example)$|_NOT_BUILT"
else
  cmake --build "$BUILD_DIR" -j"$JOBS"
fi
built=$(date +%s)

# halt_on_error / abort_on_error: the first report fails the test (no silent "recoverable" errors).
# detect_leaks: LeakSanitizer runs at exit of every test process. UBSan prints the stack of each report.
export ASAN_OPTIONS=${ASAN_OPTIONS:-detect_leaks=1:halt_on_error=1:abort_on_error=1:strict_string_checks=1:detect_stack_use_after_return=1:check_initialization_order=1}
export UBSAN_OPTIONS=${UBSAN_OPTIONS:-print_stacktrace=1:halt_on_error=1}
# deploy/lsan.supp lists leak reports to ignore in uninstrumented third-party libraries (Embree, TBB,
# OIIO); it is empty because none has been needed so far. Add a line per library only with a reason.
export LUCENT_NO_SPEED_ASSERT=1
export LSAN_OPTIONS=${LSAN_OPTIONS:-suppressions=$PWD/deploy/lsan.supp}

ctest --test-dir "$BUILD_DIR" --output-on-failure -j"$JOBS" --timeout "$CTEST_TIMEOUT" \
  -LE 'accuracy|fuzz|clients' -E "$EXCLUDE"
end=$(date +%s)
echo "sanitize.sh: build $((built - start)) s, tests $((end - built)) s"
