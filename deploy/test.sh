#!/usr/bin/env bash
# Installs what is missing, builds (Release) and runs the whole test suite, then the whole suite again
# under AddressSanitizer + UndefinedBehaviorSanitizer, then a bounded fuzzing step. Exits non-zero on
# any failure. Idempotent.
#
#   deploy/test.sh                 everything (what CI runs)
#   LUCENT_SANITIZE=0 deploy/test.sh   skip the sanitizer pass (quicker local runs)
#   LUCENT_SANITIZE=units deploy/test.sh  the sanitizer pass over the renderer's unit tests only
#   LUCENT_FUZZ_SECONDS=0 deploy/test.sh  skip the bounded fuzzing step (default 20 s per fuzzer)
#   LUCENT_CONTAINERS=1 deploy/test.sh    also the container step locally (CI=true runs it by default;
#                                         LUCENT_CONTAINERS=0 skips it there)
set -euo pipefail
cd "$(dirname "$0")/.."
asan_total=0
start=$(date +%s)
# The image, docker-compose single node and scale-out with podman (deploy/container-test.sh): in CI, or
# locally when asked (it installs podman and docker-compose and needs root or sudo).
containers=${LUCENT_CONTAINERS:-0}
if [[ "${CI:-}" == true && -z "${LUCENT_CONTAINERS:-}" ]]; then containers=1; fi
# With the container step ahead, the host's headers are brought to the image's versions first (deps.sh
# says why): the image build then reuses this build's compiler cache.
if [[ "$containers" == 1 ]]; then export LUCENT_DEPS_UPGRADE=1; fi
bash deploy/deps.sh
# The container step's packages and base images (debootstrap: mostly download and unpack) are made in
# the background while the host builds and tests; the step itself waits for them.
prep_pid=""
if [[ "$containers" == 1 ]]; then
  prep_log=$(mktemp)
  bash deploy/container-test.sh --prepare-only >"$prep_log" 2>&1 &
  prep_pid=$!
fi

JOBS=${JOBS:-$(nproc)}
# ccache (when present) keys on paths relative to the checkout, so clones in other folders share it.
export CCACHE_BASEDIR="$PWD"
generator=()
if [[ ! -f build/CMakeCache.txt ]] && command -v ninja >/dev/null; then generator=(-G Ninja); fi
cmake -S . -B build "${generator[@]}" -DCMAKE_BUILD_TYPE=Release
cmake --build build -j"$JOBS"
built=$(date +%s)
log=$(mktemp)
trap 'rm -f "$log" "${prep_log:-}"' EXIT
ctest --test-dir build --output-on-failure -j"$JOBS" --timeout 900 | tee "$log"
main_total=$(sed -nE 's/.* tests failed out of ([0-9]+).*/\1/p' "$log" | tail -1)
tested=$(date +%s)
echo "test.sh: deps+build $((built - start)) s, tests $((tested - built)) s"

case "${LUCENT_SANITIZE:-full}" in
  0 | off | no) ;;
  units)
    # Only the unit-test executables of the renderer core (kernels, parser, BSDFs, film, rasterizer).
    BUILD_DIR=build-asan-units \
      SANITIZE_TARGETS="test_scene test_geometry test_image test_shading test_trace test_render test_raster test_stability" \
      bash deploy/sanitize.sh | tee "$log"
    asan_total=$(sed -nE 's/.* tests failed out of ([0-9]+).*/\1/p' "$log" | tail -1)
    ;;
  *)
    # The whole suite: every test executable, the CLI, lucentd (HTTP, SQLite, restart), the Redis
    # cluster processes and the browser test run instrumented (deploy/sanitize.sh says what is not).
    bash deploy/sanitize.sh | tee "$log"
    asan_total=$(sed -nE 's/.* tests failed out of ([0-9]+).*/\1/p' "$log" | tail -1)
    ;;
esac
# libFuzzer over the scene parser, OBJ/MTL import and the HTTP job routes, from the committed corpora.
if [[ "${LUCENT_FUZZ_SECONDS:-20}" != 0 ]]; then
  FUZZ_SECONDS=${LUCENT_FUZZ_SECONDS:-20} bash deploy/fuzz.sh
fi
if [[ "$containers" == 1 ]]; then
  containers_start=$(date +%s)
  if ! wait "$prep_pid"; then
    cat "$prep_log" >&2
    echo "test.sh: the container step's preparation failed" >&2
    exit 1
  fi
  sed 's/^/  (background) /' "$prep_log"
  echo "test.sh: waited $(($(date +%s) - containers_start)) s for the container step's preparation"
  bash deploy/container-test.sh
  echo "test.sh: containers $(($(date +%s) - containers_start)) s"
fi
echo "test.sh: total $(($(date +%s) - start)) s (Release suite: ${main_total:-0} tests, under ASan+UBSan: ${asan_total:-0})"
# Every step above exits non-zero on a failure (set -e, pipefail), so reaching here means all passed.
echo "lucent: $((${main_total:-0} + ${asan_total:-0})) passed, 0 failed"
