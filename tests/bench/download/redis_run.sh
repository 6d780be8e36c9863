#!/usr/bin/env bash
# Memory of concurrent repeat downloads of a finished image in scale-out mode, where the API has no file
# of it and the image lives in Redis. Starts deploy/cluster.sh (Redis, one API, one worker of 2 threads),
# renders one Cornell box job of WIDTH x HEIGHT at 2 spp (a tiled job: its final tiles are in Redis),
# downloads the EXR once, then CLIENTS curls download it again at once, each at most RATE bytes/s so that
# they overlap. Prints the API's VmHWM after the first download and after the repeats, and checks every
# repeat against the first.
#
#   tests/bench/download/redis_run.sh [BIN_DIR] [WIDTH] [HEIGHT] [CLIENTS] [RATE]   (defaults: build/bin 2048 2048 8 20M)
set -euo pipefail
here=$(cd "$(dirname "$0")/../../.." && pwd)
BIN=${1:-$here/build/bin}
W=${2:-2048}
H=${3:-2048}
N=${4:-8}
RATE=${5:-20M}
tmp=$(mktemp -d)
port=$((21000 + RANDOM % 5000))
rport=$((26000 + RANDOM % 5000))
cpid=
trap '[ -n "$cpid" ] && kill $cpid 2>/dev/null && wait $cpid 2>/dev/null; rm -rf "$tmp"' EXIT
"$here/deploy/cluster.sh" --workers 1 --threads 2 --port "$port" --redis-port "$rport" --data "$tmp/cluster" \
  --bin "$BIN" > "$tmp/cluster.log" 2>&1 &
cpid=$!
url=http://127.0.0.1:$port
for _ in $(seq 150); do curl -sf "$url/healthz" > /dev/null 2>&1 && break; sleep 0.2; done
python3 "$here/tests/bench/cornell_scene.py" "$W" "$H" 2 > "$tmp/scene.json"
id=$(curl -sf -X POST --data-binary @"$tmp/scene.json" "$url/v1/jobs" | python3 -c 'import json,sys; print(json.load(sys.stdin)["id"])')
state=
for _ in $(seq 1200); do
  state=$(curl -sf "$url/v1/jobs/$id" | python3 -c 'import json,sys; print(json.load(sys.stdin)["state"])')
  case "$state" in done|failed|cancelled) break ;; esac
  sleep 0.5
done
[ "$state" = done ] || { echo "job ended $state" >&2; exit 1; }
api=$(pgrep -f "lucentd --role api .*--port $port" | head -1)
curl -sf -o "$tmp/first.exr" "$url/v1/jobs/$id/image?format=exr"
hwm() { awk '/VmHWM/ {print $2}' "/proc/$api/status"; }
# CLIENTS downloads of FORMAT at once into $tmp/NAME<k>.FORMAT; `equal` says whether all match REFERENCE.
download_all() { # FORMAT NAME REFERENCE
  local pids=() k
  for k in $(seq "$N"); do
    curl -sf --limit-rate "$RATE" -o "$tmp/$2$k.$1" "$url/v1/jobs/$id/image?format=$1" &
    pids+=($!)
  done
  wait "${pids[@]}"
  equal=yes
  for k in $(seq "$N"); do cmp -s "$3" "$tmp/$2$k.$1" || equal=no; done
}
before=$(hwm)
download_all exr d "$tmp/first.exr"
after=$(hwm)
echo "scale-out API ($BIN): ${W}x${H} EXR of $(stat -c %s "$tmp/first.exr") bytes; VmHWM after one download $before kB," \
  "after $N concurrent repeats $after kB (+$(((after - before) / 1024)) MiB); every repeat equal to the first: $equal"
# Then CLIENTS first downloads of the PNG at once (the clients of one "image" event): one of them reads
# and encodes the image, the others wait for it.
download_all png p "$tmp/p1.png"
after_png=$(hwm)
echo "  then $N concurrent first PNG downloads ($(stat -c %s "$tmp/p1.png") bytes): VmHWM $after_png kB" \
  "(+$(((after_png - after) / 1024)) MiB); all equal: $equal"
