#!/usr/bin/env bash
# Lucent against Blender Cycles (Debian's `blender`, CPU) on one scene, side by side in one run: time
# and relative RMSE (CONTRACT §4, eps 0.01) at equal spp, each against its own converged reference, the
# two references against each other (bias), and the time Lucent needs to reach Cycles' error at 64 spp.
#
#   tests/bench/cycles/run.sh [SCENE.json]        default: ../shared/scenes/cornell-classic.json
#   SPP=16,64,256 REPEATS=3 THREADS=2 LUCENT_REF_SPP=16384 CYCLES_REF_SPP=8192 tests/bench/cycles/run.sh
#   FIT_SPP="8 24 32 48 96 128" (extra Lucent points for the time-to-error interpolation; "" for none)
#
# Cycles runs with the settings a fair comparison needs (cycles_scene.py: box filter 1 px, no clamping,
# no adaptive sampling, no denoising, no light threshold, one-sided lamp). References are cached in
# $BUILD_DIR/cycles-cache/<scene>/ (delete it after a renderer change). Times are the renderers' own
# render times (Lucent: --stats "seconds", parse and BVH excluded; Cycles: the render call with
# persistent data, after a warm-up render), medians of REPEATS; Lucent is timed before and after Cycles
# so that drift in the machine's load shows as a difference between the two Lucent columns.
set -euo pipefail
root="$(cd "$(dirname "${BASH_SOURCE[0]}")/../../.." && pwd)"
build="${BUILD_DIR:-$root/build}"
scene="$(realpath "${1:-$root/../shared/scenes/cornell-classic.json}")"
SPP=${SPP:-16,64,256}
REPEATS=${REPEATS:-3}
THREADS=${THREADS:-2}
LUCENT_REF_SPP=${LUCENT_REF_SPP:-16384}
CYCLES_REF_SPP=${CYCLES_REF_SPP:-8192}
command -v blender >/dev/null || { echo "run.sh: needs Debian's blender (apt-get install blender)" >&2; exit 2; }
if [ ! -x "$build/bin/lucent" ]; then
  cmake -S "$root" -B "$build" -G Ninja -DCMAKE_BUILD_TYPE=Release
fi
cmake --build "$build" -j"$(nproc)" --target lucent >/dev/null
lucent="$build/bin/lucent"
cache="$build/cycles-cache/$(basename "$scene" .json)"
mkdir -p "$cache"

# Lucent's own seconds (render alone), the median of REPEATS renders of SPP samples.
lucent_time() { # spp out.exr
  local t=()
  for _ in $(seq "$REPEATS"); do
    "$lucent" render "$scene" -o "$2" --spp "$1" --threads "$THREADS" --quiet --stats "$cache/stats.json"
    t+=("$(python3 -c 'import json,sys; print(json.load(open(sys.argv[1]))["seconds"])' "$cache/stats.json")")
  done
  printf '%s\n' "${t[@]}" | sort -g | sed -n "$(((REPEATS + 1) / 2))p"
}

lref="$cache/lucent-ref-$LUCENT_REF_SPP.exr"
if [ ! -f "$lref" ]; then
  # Its own seed, so the reference's noise is independent of the measured renders (seed 0).
  tmp="$cache/ref-scene.json"
  python3 - "$scene" "$tmp" <<'EOF'
import json, sys
s = json.load(open(sys.argv[1])); s.setdefault("render", {})["seed"] = 1000003
s["render"].pop("seconds", None); s["render"].pop("target_error", None)
json.dump(s, open(sys.argv[2], "w"))
EOF
  echo "run.sh: rendering Lucent's reference at $LUCENT_REF_SPP spp (cached)" >&2
  "$lucent" render "$tmp" -o "$lref" --spp "$LUCENT_REF_SPP" --threads "$THREADS" --quiet
fi

declare -A before after fit
IFS=, read -ra spps <<<"$SPP"
lucent_args=()
for s in "${spps[@]}"; do
  before[$s]=$(lucent_time "$s" "$cache/lucent-$s.exr"); lucent_args+=(--lucent "$s=$cache/lucent-$s.exr")
done
# Extra Lucent sample counts around the measured ones, for the time-to-Cycles'-error interpolation.
for s in ${FIT_SPP-8 24 32 48 96 128}; do
  [ -n "${before[$s]:-}" ] && continue
  fit[$s]=$(lucent_time "$s" "$cache/fit-$s.exr"); lucent_args+=(--lucent "$s=$cache/fit-$s.exr")
done

out=$(blender -b --factory-startup --python "$root/tests/bench/cycles/cycles_scene.py" -- \
  --scene "$scene" --out "$cache" --spp "$SPP" --repeats "$REPEATS" --ref-spp "$CYCLES_REF_SPP" \
  --threads "$THREADS" --lucent-ref "$lref" "${lucent_args[@]}" 2>&1 | sed -n 's/^CYCLES_RESULT //p')
[ -n "$out" ] || { echo "run.sh: Blender printed no result" >&2; exit 1; }
for s in "${spps[@]}"; do after[$s]=$(lucent_time "$s" "$cache/lucent-$s.exr"); done

# The two-process control: two single-thread Lucent renders at once against one alone. Near 1.0 means
# the machine had two free cores during this run; well above 1.0 means the figures above shared a core.
one=$( { /usr/bin/time -f %e "$lucent" render "$scene" -o "$cache/c1.exr" --spp 16 --threads 1 --quiet; } 2>&1 | tail -1)
two=$( { /usr/bin/time -f %e "$lucent" render "$scene" -o "$cache/c2.exr" --spp 16 --threads 1 --quiet & \
         /usr/bin/time -f %e "$lucent" render "$scene" -o "$cache/c3.exr" --spp 16 --threads 1 --quiet; wait; } 2>&1 | sort -g | tail -1)

python3 - "$out" "$one" "$two" "$THREADS" "$scene" \
  "$(for s in "${spps[@]}"; do echo -n "$s:${before[$s]}:${after[$s]},"; done)" \
  "$(for s in "${!fit[@]}"; do echo -n "$s:${fit[$s]},"; done)" <<'EOF'
import json, math, sys
res = json.loads(sys.argv[1]); one, two = float(sys.argv[2]), float(sys.argv[3])
times = {int(a): (float(b), float(c)) for a, b, c in (x.split(":") for x in sys.argv[6].strip(",").split(","))}
fit = {int(a): float(b) for a, b in (x.split(":") for x in sys.argv[7].strip(",").split(",") if x)}
lucent = {r["spp"]: r for r in res.get("lucent", [])}
print(f"scene {sys.argv[5]}, {sys.argv[4]} threads, Blender {res['blender']}; references: "
      f"Cycles {res['ref_spp']} spp, Lucent own (cached)")
print(f"{'spp':>5} | {'Cycles s':>9} {'Cycles rRMSE':>12} | {'Lucent s (before/after)':>24} {'Lucent rRMSE':>12} | time ratio L/C")
for r in res["rows"]:
    s = r["spp"]; b, a = times[s]; l = lucent[s]
    print(f"{s:>5} | {r['seconds_median']:>9.3f} {r['rel_rmse']:>12.4f} | {b:>11.3f} / {a:<10.3f} "
          f"{l['rel_rmse']:>12.4f} | {min(a, b) / r['seconds_median']:.2f}")
if "lucent_ref_vs_cycles_ref" in res:
    c = res["lucent_ref_vs_cycles_ref"]
    print(f"Lucent reference vs Cycles reference: relative RMSE {c['rel_rmse']:.4f}, mean ratio {c['mean_ratio']:.4f}")
# Time Lucent needs for Cycles' 64-spp error: log-log interpolation of (seconds, true error) points.
c64 = next((r for r in res["rows"] if r["spp"] == 64), None)
pts = sorted((min(times[s]) if s in times else fit[s], lucent[s]["rel_rmse"]) for s in lucent if s in times or s in fit)
if c64 and len(pts) >= 2:
    target = c64["rel_rmse"]; t_need = None
    for (t0, e0), (t1, e1) in zip(pts, pts[1:]):
        if e0 >= target >= e1 and e0 > e1:
            f = math.log(e0 / target) / math.log(e0 / e1)
            t_need = math.exp(math.log(t0) + f * (math.log(t1) - math.log(t0)))
            break
    if t_need is None and pts[0][1] <= target:
        t_need = pts[0][0]  # already below at the cheapest point
    if t_need:
        print(f"Lucent reaches Cycles' 64-spp error ({target:.4f}) in {t_need:.3f} s = "
              f"{t_need / c64['seconds_median']:.2f}x Cycles' time (goal <= 0.5)")
    else:
        print(f"Lucent does not reach Cycles' 64-spp error ({target:.4f}) within the measured points")
print(f"control: two single-thread renders at once {two:.2f} s vs one alone {one:.2f} s "
      f"(ratio {two / one:.2f}; near 1.0 = two free cores)")
EOF
