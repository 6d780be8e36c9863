#!/usr/bin/env bash
# Compact textures (issue 27): set-up memory and time of many big textures, and texture lookup speed,
# of two `lucent` binaries side by side (BEFORE: e.g. a build of main; AFTER: this tree's).
#
#   tests/bench/textures/run.sh BEFORE [AFTER] [RUNS] [SETUP_RUNS]   (defaults: build/bin/lucent, 5, 3;
#   SETUP_RUNS 0 skips part 1)
#
# 1. Eight grey 4096x4096 PNGs (make_scene.py): peak RSS, set-up seconds (--stats setup_seconds) and the
#    CPU seconds of the whole run, median of SETUP_RUNS for each binary.
# 2. scenes/textured.json in path and raster mode, and a control without image textures
#    (scenes/cornell.json at 256x256, 16 spp): render seconds (--stats seconds), BEFORE and AFTER
#    alternating run by run, median of RUNS, the ratio AFTER/BEFORE. The control's ratio is the
#    machine's drift and the binaries' difference outside textures; the textured ratios are to be read
#    against it. The images of the two binaries are compared (identical, or the largest difference).
# The machine is shared: read CPU seconds and the ratios of one run, not absolute wall times.
set -euo pipefail
BEFORE=$1
AFTER=${2:-build/bin/lucent}
RUNS=${3:-5}
SETUP_RUNS=${4:-3}
here=$(cd "$(dirname "$0")/../../.." && pwd)
tmp=$(mktemp -d)
trap 'rm -rf "$tmp"' EXIT
python3 "$here/tests/bench/textures/make_scene.py" "$tmp/eight" 8
python3 - "$here/scenes/cornell.json" "$tmp/control.json" <<'PY'
import json, sys
s = json.load(open(sys.argv[1])); s["film"] = {"width": 256, "height": 256}; s["render"]["spp"] = 16
json.dump(s, open(sys.argv[2], "w"))
PY
cp -r "$here/scenes/textures" "$tmp/textures"
cp "$here/scenes/textured.json" "$tmp/textured.json"

run() {  # binary scene mode out -> "render_s setup_s cpu_s rss_kb"
  local bin=$1 scene=$2 mode=$3 out=$4
  /usr/bin/time -f "%U %S %M" -o "$tmp/time" "$bin" render "$scene" --mode "$mode" -o "$out" --stats "$tmp/stats.json" --quiet
  python3 - "$tmp/stats.json" "$tmp/time" <<'PY'
import json, sys
s = json.load(open(sys.argv[1])); u, k, m = open(sys.argv[2]).read().split()[-3:]
print(s["seconds"], s["setup_seconds"], float(u) + float(k), m)
PY
}

if [ "$SETUP_RUNS" -gt 0 ]; then
echo "== 8 x 4096^2 grey PNGs: set-up (median of $SETUP_RUNS)"
for which in BEFORE AFTER; do
  bin=$BEFORE; [ $which = AFTER ] && bin=$AFTER
  : > "$tmp/setup.$which"
  for i in $(seq "$SETUP_RUNS"); do run "$bin" "$tmp/eight/scene.json" path "$tmp/eight.$which.exr" >> "$tmp/setup.$which"; done
done
python3 - "$tmp" <<'PY'
import statistics, sys
for which in ("BEFORE", "AFTER"):
    rows = [list(map(float, l.split())) for l in open(f"{sys.argv[1]}/setup.{which}")]
    med = lambda k: statistics.median(r[k] for r in rows)
    print(f"  {which:6}  peak RSS {med(3) / 1024:7.0f} MiB   set-up {med(1):6.2f} s   CPU {med(2):6.2f} s")
PY
fi

echo "== render seconds, alternating BEFORE / AFTER, median of $RUNS"
for case in "textured.json path" "textured.json raster" "control.json path"; do
  set -- $case
  : > "$tmp/r.BEFORE"; : > "$tmp/r.AFTER"
  for i in $(seq "$RUNS"); do
    run "$BEFORE" "$tmp/$1" "$2" "$tmp/b.exr" >> "$tmp/r.BEFORE"
    run "$AFTER" "$tmp/$1" "$2" "$tmp/a.exr" >> "$tmp/r.AFTER"
  done
  if cmp -s "$tmp/b.exr" "$tmp/a.exr"; then same="identical files"
  else same=$( (oiiotool --diff "$tmp/b.exr" "$tmp/a.exr" 2>&1 || true) | grep -E "PASS|FAIL|WARNING|Mean error|Max error" | tr -s ' ' | paste -sd ';' -); fi
  python3 - "$tmp" "$1 $2" "$same" <<'PY'
import statistics, sys
b = statistics.median(float(l.split()[0]) for l in open(f"{sys.argv[1]}/r.BEFORE"))
a = statistics.median(float(l.split()[0]) for l in open(f"{sys.argv[1]}/r.AFTER"))
print(f"  {sys.argv[2]:22}  before {b:7.3f} s   after {a:7.3f} s   after/before {a / b:5.3f}   images: {sys.argv[3]}")
PY
done
