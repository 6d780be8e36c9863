#!/usr/bin/env bash
# Usage: run_browser_test.sh LUCENTD NODE_DIR OUT_DIR [TEST.mjs]
# Installs playwright-core into NODE_DIR when missing, starts lucentd on a free loopback port with a fresh
# --data folder and an empty --assets folder (files reach it only by upload), and runs TEST.mjs (default
# preview_test.mjs) against it with Debian's chromium.
set -euo pipefail
LUCENTD=$1 NODE_DIR=$2 OUT_DIR=$3 TEST=${4:-preview_test.mjs}
HERE=$(cd "$(dirname "$0")" && pwd)
CHROMIUM=${CHROMIUM:-/usr/bin/chromium}
if [[ ! -x "$CHROMIUM" ]]; then
  echo "SKIP: $CHROMIUM not found (Debian package chromium)" >&2
  exit 77
fi
if [[ ! -f "$NODE_DIR/node_modules/playwright-core/package.json" ]]; then
  mkdir -p "$NODE_DIR"
  # playwright-core has no browser download step; it drives the system chromium.
  npm install --prefix "$NODE_DIR" --no-audit --no-fund --loglevel=error playwright-core@1 >&2
fi
mkdir -p "$OUT_DIR"
DATA=$(mktemp -d)
ASSETS=$(mktemp -d)
PROFILE=$(mktemp -d)
PORT=$(python3 -c 'import socket; s=socket.socket(); s.bind(("127.0.0.1",0)); print(s.getsockname()[1])')
"$LUCENTD" --host 127.0.0.1 --port "$PORT" --data "$DATA" --assets "$ASSETS" --publish-ms 150 \
  2> "$OUT_DIR/lucentd-${TEST%.mjs}.log" &
PID=$!
cleanup() { kill "$PID" 2>/dev/null || true; wait "$PID" 2>/dev/null || true; rm -rf "$DATA" "$ASSETS" "$PROFILE"; }
trap cleanup EXIT
for _ in $(seq 1 100); do
  curl -fs "http://127.0.0.1:$PORT/healthz" >/dev/null 2>&1 && break
  sleep 0.1
done
NODE_PATH="$NODE_DIR/node_modules" node "$HERE/$TEST" "http://127.0.0.1:$PORT" "$CHROMIUM" \
  "$PROFILE" "$OUT_DIR/${TEST%_test.mjs}.png"
