#!/usr/bin/env bash
# Big frames (issue 15): the same Cornell box job through `lucent render` and through an embedded lucentd
# (SQLite queue, 1 worker), run side by side so that both see the same machine load. Prints, for each,
# peak RSS, CPU seconds (user + sys, steadier than wall time on a shared machine) and render seconds,
# and the server's overhead against the CLI (its checkpoints, partial images and events included).
#
#   tests/bench/bigframe/run.sh [BUILD_DIR] [WIDTH] [HEIGHT] [SPP]     (defaults: build 3840 2160 8)
#   LUCENTD_ARGS="--preview-pixels 921600" tests/bench/bigframe/run.sh ...   (extra lucentd options)
set -euo pipefail
B=${1:-build}
W=${2:-3840}
H=${3:-2160}
SPP=${4:-8}
here=$(cd "$(dirname "$0")/../../.." && pwd)
tmp=$(mktemp -d)
trap 'kill $dpid 2>/dev/null || true; rm -rf "$tmp"' EXIT
python3 "$here/tests/bench/cornell_scene.py" "$W" "$H" "$SPP" > "$tmp/scene.json"
port=$((20000 + RANDOM % 20000))
/usr/bin/time -v "$B/bin/lucentd" --port "$port" --data "$tmp/data" --workers 1 --threads 1 --log-level warn ${LUCENTD_ARGS:-} \
  2> "$tmp/d.time" &
dpid=$!
for _ in $(seq 600); do curl -sf "http://127.0.0.1:$port/healthz" > /dev/null 2>&1 && break; sleep 0.1; done
/usr/bin/time -v "$B/bin/lucent" render "$tmp/scene.json" -o "$tmp/cli.exr" --threads 1 --quiet --stats "$tmp/cli.json" \
  2> "$tmp/cli.time" &
cpid=$!
id=$(curl -sf -X POST --data-binary @"$tmp/scene.json" "http://127.0.0.1:$port/v1/jobs" | python3 -c 'import json,sys; print(json.load(sys.stdin)["id"])')
# Follow the events like a user's browser would (partial images announced, the PNG fetched on each).
( curl -sN "http://127.0.0.1:$port/v1/jobs/$id/events" | while IFS= read -r line; do
    case "$line" in data:*\"url\"*) curl -sf -o /dev/null "http://127.0.0.1:$port/v1/jobs/$id/image?format=png" || true ;; esac
  done ) > /dev/null 2>&1 &
epid=$!
while :; do
  state=$(curl -sf "http://127.0.0.1:$port/v1/jobs/$id" | python3 -c 'import json,sys; print(json.load(sys.stdin)["state"])')
  case "$state" in done|failed|cancelled) break ;; esac
  sleep 1
done
curl -sf "http://127.0.0.1:$port/v1/jobs/$id" > "$tmp/job.json"
wait "$cpid"
pkill -TERM -P "$dpid"; wait "$dpid" || true  # lucentd itself, so that time(1) reports it
kill "$epid" 2>/dev/null || true
python3 - "$tmp" "$W" "$H" "$SPP" "$state" <<'PY'
import json, re, sys
tmp, W, H, spp, state = sys.argv[1:6]
def tv(path):
    t = open(path).read()
    g = lambda k: float(re.search(re.escape(k) + r":\s*([\d.]+)", t).group(1))
    return g("Maximum resident set size (kbytes)") / 1024.0, g("User time (seconds)") + g("System time (seconds)")
crss, ccpu = tv(f"{tmp}/cli.time")
drss, dcpu = tv(f"{tmp}/d.time")
cli = json.load(open(f"{tmp}/cli.json"))
job = json.load(open(f"{tmp}/job.json"))
rep = {"seconds": (job.get("progress") or {}).get("seconds", float("nan"))}
print(f"Cornell {W}x{H}, {spp} spp, 1 thread each, side by side; server job {state}")
print(f"{'':>22} {'peak RSS MB':>12} {'CPU s':>8} {'render s':>9}")
print(f"{'lucent render':>22} {crss:12.0f} {ccpu:8.1f} {cli.get('seconds', float('nan')):9.1f}")
print(f"{'lucentd (embedded)':>22} {drss:12.0f} {dcpu:8.1f} {rep.get('seconds', float('nan')):9.1f}")
print(f"server overhead: CPU {100.0 * (dcpu / ccpu - 1.0):+.1f} %, render seconds {100.0 * (rep.get('seconds', 0) / cli.get('seconds', 1) - 1.0):+.1f} %")
PY
