#!/usr/bin/env bash
# Usage: run_openapi_checks.sh LUCENTD NODE_DIR API_MD OUT_DIR
# Installs the pinned validators (package-lock.json) into NODE_DIR with `npm ci` when the lock file
# changed, starts lucentd on a free loopback port, fetches GET /v1/openapi.json and runs
#   1. Redocly's linter over it (OpenAPI 3.1 structure, $refs, the recommended rules: redocly.yaml);
#   2. check_document.mjs: Ajv (JSON Schema 2020-12) over every example of docs/api.md marked with the
#      schema it shows, and over live answers of the server to the requests the document describes.
set -euo pipefail
LUCENTD=$1 NODE_DIR=$2 API_MD=$3 OUT_DIR=$4
HERE=$(cd "$(dirname "$0")" && pwd)
if ! command -v node >/dev/null || ! command -v npm >/dev/null; then
  echo "node/npm not found (deploy/deps.sh installs them)" >&2
  if [[ -n "${CI:-}" ]]; then exit 1; fi
  exit 77
fi
mkdir -p "$NODE_DIR" "$OUT_DIR"
# npm ci wipes node_modules and installs exactly the lock file: run it only when the lock changed.
stamp="$NODE_DIR/.lock.sha256"
want=$(sha256sum "$HERE/package-lock.json" | cut -d' ' -f1)
if [[ ! -f "$stamp" || "$(cat "$stamp")" != "$want" || ! -x "$NODE_DIR/node_modules/.bin/redocly" ]]; then
  cp "$HERE/package.json" "$HERE/package-lock.json" "$NODE_DIR/"
  (cd "$NODE_DIR" && npm ci --no-audit --no-fund --loglevel=error >&2)
  echo "$want" > "$stamp"
fi
DATA=$(mktemp -d)
PORT=$(python3 -c 'import socket; s=socket.socket(); s.bind(("127.0.0.1",0)); print(s.getsockname()[1])')
"$LUCENTD" --host 127.0.0.1 --port "$PORT" --data "$DATA" --assets "$DATA" 2> "$OUT_DIR/lucentd-openapi.log" &
PID=$!
cleanup() { kill "$PID" 2>/dev/null || true; wait "$PID" 2>/dev/null || true; rm -rf "$DATA"; }
trap cleanup EXIT
for _ in $(seq 1 600); do  # up to 60 s: an ASan build on a loaded machine starts slowly
  curl -fs "http://127.0.0.1:$PORT/healthz" >/dev/null 2>&1 && break
  sleep 0.1
done
curl -fsS "http://127.0.0.1:$PORT/v1/openapi.json" -o "$OUT_DIR/openapi.json"
# No telemetry, no update check: CI has no business phoning home.
export REDOCLY_TELEMETRY=off REDOCLY_SUPPRESS_UPDATE_NOTICE=true NO_UPDATE_NOTIFIER=1
"$NODE_DIR/node_modules/.bin/redocly" lint --config "$HERE/redocly.yaml" --format stylish "$OUT_DIR/openapi.json"
NODE_PATH="$NODE_DIR/node_modules" node "$HERE/check_document.mjs" "$OUT_DIR/openapi.json" "$API_MD" \
  "http://127.0.0.1:$PORT"
