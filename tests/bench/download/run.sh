#!/usr/bin/env bash
# Memory of concurrent downloads of a finished image (GET /v1/jobs/ID/image?format=exr). Renders one
# Cornell box job of WIDTH x HEIGHT at 1 spp, restarts lucentd on the same --data (so its peak holds no
# render), then CLIENTS curls download the EXR at once, each at most RATE bytes/s so that they overlap.
# Prints lucentd's VmHWM before and after the downloads and checks every download against the file.
#
#   tests/bench/download/run.sh [BUILD_DIR] [WIDTH] [HEIGHT] [CLIENTS] [RATE]   (defaults: build 2048 2048 8 20M)
#   LUCENTD=/path/to/other/lucentd tests/bench/download/run.sh ...   (serve the downloads with another binary)
set -euo pipefail
B=${1:-build}
W=${2:-2048}
H=${3:-2048}
N=${4:-8}
RATE=${5:-20M}
SERVE=${LUCENTD:-$B/bin/lucentd}
here=$(cd "$(dirname "$0")/../../.." && pwd)
tmp=$(mktemp -d)
dpid=
trap '[ -n "$dpid" ] && kill $dpid 2>/dev/null; rm -rf "$tmp"' EXIT
python3 "$here/tests/bench/cornell_scene.py" "$W" "$H" 1 > "$tmp/scene.json"
port=$((20000 + RANDOM % 20000))
url=http://127.0.0.1:$port
start() {
  "$1" --port "$port" --data "$tmp/data" --assets "$here/scenes" --max-pixels $((W * H)) --log-level warn 2>> "$tmp/d.log" &
  dpid=$!
  for _ in $(seq 600); do curl -sf "$url/healthz" > /dev/null 2>&1 && return; sleep 0.1; done
  echo "lucentd did not start" >&2; cat "$tmp/d.log" >&2; exit 1
}
stop() { kill "$dpid"; wait "$dpid" 2>/dev/null || true; dpid=; }
hwm() { awk '/VmHWM/ {print $2}' "/proc/$dpid/status"; }

start "$B/bin/lucentd"
id=$(curl -sf -X POST --data-binary @"$tmp/scene.json" "$url/v1/jobs" | python3 -c 'import json,sys; print(json.load(sys.stdin)["id"])')
until curl -sf "$url/v1/jobs/$id" | grep -q '"state":"done"'; do sleep 0.2; done
stop
file="$tmp/data/jobs/$id/image.exr"

start "$SERVE"
before=$(hwm)
pids=()
for i in $(seq "$N"); do
  curl -sf --limit-rate "$RATE" -o "$tmp/dl$i.exr" "$url/v1/jobs/$id/image?format=exr" & pids+=($!)
done
wait "${pids[@]}"
after=$(hwm)
stop
for i in $(seq "$N"); do cmp -s "$file" "$tmp/dl$i.exr" || { echo "download $i differs from the file" >&2; exit 1; }; done
echo "lucentd: $SERVE"
echo "EXR ${W}x${H}: $(stat -c %s "$file") bytes; $N concurrent downloads, each identical to the file"
echo "VmHWM before: $before kB  after: $after kB  growth: $((after - before)) kB"
