#!/usr/bin/env bash
# CI step: the libFuzzer targets (scene parser, OBJ/MTL import, glTF/GLB import, HTTP job routes) built
# with clang, ASan+UBSan and coverage instrumentation, each run for a bounded time from its committed corpus.
#   deploy/fuzz.sh                  FUZZ_SECONDS=30 per target (default)
#   FUZZ_SECONDS=600 deploy/fuzz.sh   a longer local run
# The fuzzers are built in deploy/sanitize.sh's tree (build-asan: clang, ASan+UBSan, LUCENT_FUZZ=ON) when
# that exists, so CI compiles the instrumented libraries once; otherwise in their own tree, build-fuzz.
# New inputs go to a scratch folder, never into tests/fuzz/corpus (add interesting ones by hand).
# A crash, leak, sanitizer report or per-input timeout fails the step and leaves the input in the scratch
# folder (its path is printed).
set -euo pipefail
cd "$(dirname "$0")/.."
if [[ -z ${BUILD_DIR:-} ]]; then
  BUILD_DIR=build-fuzz
  if grep -q '^LUCENT_FUZZ:BOOL=ON' build-asan/CMakeCache.txt 2>/dev/null; then BUILD_DIR=build-asan; fi
fi
JOBS=${JOBS:-$(nproc)}
SECONDS_EACH=${FUZZ_SECONDS:-30}
export CCACHE_BASEDIR="$PWD"

if ! command -v clang++ >/dev/null; then
  echo "fuzz.sh: clang++ not installed (deploy/deps.sh installs it)" >&2
  exit 1
fi
if [[ $BUILD_DIR != build-asan ]]; then
  cmake -S . -B "$BUILD_DIR" -G Ninja -DCMAKE_BUILD_TYPE=Release \
    -DCMAKE_C_COMPILER=clang -DCMAKE_CXX_COMPILER=clang++ \
    -DLUCENT_FUZZ=ON -DLUCENT_SANITIZE=ON -DLUCENT_TESTS=ON -DLUCENT_BENCH=OFF >/dev/null
fi
cmake --build "$BUILD_DIR" -j"$JOBS" --target scene_fuzzer obj_fuzzer gltf_fuzzer http_fuzzer

scratch=$(mktemp -d /tmp/lucent-fuzz.XXXXXX)
status=0
for target in scene:scene_fuzzer obj:obj_fuzzer gltf:gltf_fuzzer http:http_fuzzer; do
  corpus=${target%%:*} bin=${target##*:}
  mkdir -p "$scratch/$corpus"
  echo "fuzz.sh: $bin for ${SECONDS_EACH} s on tests/fuzz/corpus/$corpus"
  if ! (cd "$scratch" && "$OLDPWD/$BUILD_DIR/bin/$bin" -max_total_time="$SECONDS_EACH" -max_len=65536 -timeout=10 \
        -rss_limit_mb=4096 -print_final_stats=1 "$scratch/$corpus" "$OLDPWD/tests/fuzz/corpus/$corpus" \
        >"$scratch/$corpus.log" 2>&1); then
    echo "fuzz.sh: $bin FAILED; log and crashing input in $scratch" >&2
    tail -40 "$scratch/$corpus.log" >&2
    status=1
  else
    grep -E "stat::number_of_executed_units|Done [0-9]+ runs" "$scratch/$corpus.log" | tail -1 || true
  fi
done
[[ $status -eq 0 ]] && rm -rf "$scratch"
exit $status
