#!/usr/bin/env bash
# Regenerates docs/accuracy.md and docs/accuracy/*.svg: builds bench_accuracy (Release) in
# ${BUILD_DIR:-build} and runs it. References are cached in $BUILD_DIR/accuracy-cache, so a second run
# only re-measures. Extra arguments go to bench_accuracy (e.g. --quick, --budget 3, --threads 2).
set -euo pipefail
root="$(cd "$(dirname "${BASH_SOURCE[0]}")/../../.." && pwd)"
build="${BUILD_DIR:-$root/build}"
if [ ! -f "$build/build.ninja" ] && [ ! -f "$build/Makefile" ]; then
  cmake -S "$root" -B "$build" -G Ninja -DCMAKE_BUILD_TYPE=Release
fi
cmake --build "$build" -j"$(nproc)" --target bench_accuracy
# Run from the repository root with a relative --out, so the document names repo paths only.
cd "$root"
exec "$build/bin/bench_accuracy" --out docs/accuracy.md "$@"
