#!/usr/bin/env bash
# Installs what is missing, builds (Release) and runs lucentd in the foreground (CONTRACT §1):
#   deploy/run.sh [lucentd flags]      default: --host 127.0.0.1 --port 8080 (embedded queue)
# Flags given on the command line replace the matching default. Idempotent: safe to run again.
set -euo pipefail
cd "$(dirname "$0")/.."
bash deploy/deps.sh
JOBS=${JOBS:-$(nproc)}
cmake -S . -B build -DCMAKE_BUILD_TYPE=Release
cmake --build build -j"$JOBS" --target lucentd lucent

# Defaults, kept in step with deploy/compose.yaml (tests/server/compose_test.py checks both).
DEFAULT_HOST=127.0.0.1
DEFAULT_PORT=8080
DEFAULT_DATA=./lucent-data
DEFAULT_ASSETS=scenes
args=("$@")
has() { local f; for f in "${args[@]}"; do [[ $f == "$1" || $f == "$1="* ]] && return 0; done; return 1; }
defaults=()
has --host || defaults+=(--host "$DEFAULT_HOST")
has --port || defaults+=(--port "$DEFAULT_PORT")
has --data || defaults+=(--data "$DEFAULT_DATA")
has --assets || defaults+=(--assets "$DEFAULT_ASSETS")
exec ./build/bin/lucentd "${defaults[@]}" "${args[@]}"
