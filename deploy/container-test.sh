#!/usr/bin/env bash
# End-to-end test of deploy/Dockerfile and deploy/compose.yaml with podman + docker-compose 1.29 (the
# recipe of a machine without a Docker engine and without a reachable registry):
#   1. installs podman, docker-compose, debootstrap... when missing; writes /etc/containers/containers.conf
#      when absent (runc, ulimits this sandbox allows);
#   2. makes the base images debian:bookworm(-slim) with debootstrap from the Debian mirror and apt
#      configuration the host already uses, and a redis:7.0-bookworm STAND-IN built from Debian's
#      redis-server (not the official Redis image);
#   3. builds the Lucent image (podman build --format docker: the OCI format drops HEALTHCHECK);
#   4. single node: docker-compose up lucentd, waits for healthy, submits a scene with curl, waits for
#      done, checks the PNG (size, decodes, not black);
#   5. --profile scale: Redis + API (8081) + 3 workers; a job through the API, one worker container
#      killed (podman kill) while it holds a sample range; the job still ends done, the range reclaimed;
#   6. removes every container, volume and network it started (by name, also on failure) and stops the
#      podman API service it started. Images stay in podman's store (the cache of the next run).
# Loopback only (ports published on 127.0.0.1; the Docker API is a unix socket), every wait bounded,
# exit non-zero on any failure, one timing line per step.
#
#   deploy/container-test.sh            (root, or sudo available)
#   deploy/container-test.sh --prepare-only   steps 1 and 2 only (packages, base images): deploy/test.sh
#                                       runs this in the background while it builds, off the critical path
# Cached between runs on one machine (safe: keyed or rebuilt by content): the debootstrap tarball in
# $LUCENT_CONTAINER_CACHE (default /var/cache/lucent-containers, keyed by the mirror and apt config),
# podman's image store (base images reused when present; layer cache for the Lucent image) and the
# ccache of the image's build stage (a RUN --mount=type=cache).
set -Eeuo pipefail
cd "$(dirname "$0")/.."
# The caller's compiler cache (deploy/test.sh has just filled it), shared with the image build (same
# compiler from the same mirror; ccache locks its entries).
export LUCENT_HOST_CCACHE=${LUCENT_HOST_CCACHE:-$(ccache -k cache_dir 2>/dev/null || true)}
if [[ $(id -u) -ne 0 ]]; then
  exec sudo --preserve-env=LUCENT_CONTAINER_CACHE,LUCENT_HOST_CCACHE,CI bash "$0" "$@"
fi

PREPARE_ONLY=0
[[ ${1:-} == --prepare-only ]] && PREPARE_ONLY=1
PROJECT=lucent-ctest # compose project: containers lucent-ctest_<service>_<n>, volumes lucent-ctest_<volume>
CACHE=${LUCENT_CONTAINER_CACHE:-/var/cache/lucent-containers}
SOCK=/run/lucent-ctest-podman.sock
COMPOSE=(docker-compose -p "$PROJECT" -f deploy/compose.yaml)
export DOCKER_HOST=unix://$SOCK COMPOSE_HTTP_TIMEOUT=120
WORK=$(mktemp -d /tmp/lucent-ctest.XXXXXX)
t0=$(date +%s)
t_step=$t0
SERVICE_PID=""
PUMP_PID=""

step() { # step NAME: prints the time since the previous step
  local now
  now=$(date +%s)
  printf 'container-test: %-44s %4d s (total %d s)\n' "$1" $((now - t_step)) $((now - t0))
  t_step=$now
}
fail() {
  echo "container-test: FAIL: $*" >&2
  exit 1
}
# wait_for SECONDS WHAT CMD...: runs CMD every second until it succeeds; fails after SECONDS.
wait_for() {
  local limit=$1 what=$2 deadline
  shift 2
  deadline=$(($(date +%s) + limit))
  until "$@"; do
    (($(date +%s) < deadline)) || fail "timed out after ${limit} s waiting for $what"
    sleep 1
  done
}

cleanup() {
  local rc=$?
  set +e
  trap - ERR
  if ((rc != 0)) && [[ -S $SOCK ]]; then
    echo "container-test: --- logs of the project's containers ---" >&2
    for c in $(podman ps -a --filter "label=com.docker.compose.project=$PROJECT" --format '{{.Names}}'); do
      echo "--- $c ($(podman inspect --format '{{.State.Status}}' "$c"))" >&2
      podman logs --tail 20 "$c" >&2
    done
  fi
  [[ -n $PUMP_PID ]] && kill "$PUMP_PID" 2>/dev/null && wait "$PUMP_PID" 2>/dev/null
  if [[ -S $SOCK ]]; then
    timeout 120 "${COMPOSE[@]}" --profile scale down -v --remove-orphans -t 5 >/dev/null 2>&1
  fi
  # Backstop by name/label: whatever compose did not remove.
  for c in $(podman ps -a --filter "label=com.docker.compose.project=$PROJECT" --format '{{.Names}}'); do
    podman rm -f -t 2 "$c" >/dev/null 2>&1
  done
  for v in $(podman volume ls --filter "label=com.docker.compose.project=$PROJECT" --format '{{.Name}}'); do
    podman volume rm -f "$v" >/dev/null 2>&1
  done
  podman network rm -f "${PROJECT}_default" >/dev/null 2>&1
  [[ -n $SERVICE_PID ]] && kill "$SERVICE_PID" 2>/dev/null && wait "$SERVICE_PID" 2>/dev/null
  rm -f "$SOCK"
  rm -rf "$WORK"
  left=$(podman ps -a --filter "label=com.docker.compose.project=$PROJECT" --format '{{.Names}}')
  [[ -z $left ]] || echo "container-test: WARNING: containers left: $left" >&2
  ((rc == 0)) && echo "container-test: cleaned up; total $(($(date +%s) - t0)) s"
  exit "$rc"
}
trap cleanup EXIT
trap 'echo "container-test: FAIL: line $LINENO: $BASH_COMMAND" >&2' ERR
trap 'exit 130' INT TERM

# One run at a time on a machine (fixed ports 8080/8081, one project name).
exec 9>/run/lucent-container-test.lock
flock -w 900 9 || fail "another container-test.sh is running"

# --- 1. packages and podman configuration --------------------------------------------------------------
PACKAGES=(podman buildah runc uidmap slirp4netns fuse-overlayfs golang-github-containernetworking-plugin-dnsname
  debootstrap docker-compose curl python3 openimageio-tools)
missing=()
for p in "${PACKAGES[@]}"; do
  dpkg-query -W -f='${Status}' "$p" 2>/dev/null | grep -q "install ok installed" || missing+=("$p")
done
if ((${#missing[@]})); then
  echo "container-test: installing ${missing[*]}"
  export DEBIAN_FRONTEND=noninteractive
  timeout 600 apt-get update -qq
  timeout 900 apt-get install -y -qq --no-install-recommends "${missing[@]}" >/dev/null
fi
# The defaults do not work in this kind of sandbox: crun cannot set RLIMIT_NOFILE above the hard limit
# and does not support cgroups in hybrid mode. Written only when absent (an admin's file is kept).
if [[ ! -f /etc/containers/containers.conf ]]; then
  mkdir -p /etc/containers
  cat >/etc/containers/containers.conf <<'EOF'
# Written by Lucent's deploy/container-test.sh (podman on a machine without a Docker engine).
[containers]
default_ulimits = ["nofile=20000:20000", "nproc=32768:32768"]
[engine]
runtime = "runc"
EOF
fi
for port in 8080 8081; do
  ((PREPARE_ONLY)) && break # the ports matter for the compose steps only
  if curl -s -o /dev/null --max-time 2 "http://127.0.0.1:$port/"; then
    fail "127.0.0.1:$port is in use (compose.yaml publishes lucentd on 8080 and the API on 8081)"
  fi
done
# Leftovers of an interrupted run (killed before its trap ran) would clash by name.
for c in $(podman ps -a --filter "label=com.docker.compose.project=$PROJECT" --format '{{.Names}}'); do
  podman rm -f -t 2 "$c" >/dev/null
done
step "packages and podman configuration"

# --- 2. base images from the host's own Debian mirror -----------------------------------------------------
# The mirror the host uses for bookworm (deb822 .sources first, then sources.list).
mirror=$(cat /etc/apt/sources.list.d/*.sources 2>/dev/null | awk -v RS= '{
  u = ""; s = 0; n = split($0, L, "\n")
  for (i = 1; i <= n; i++) {
    if (L[i] ~ /^URIs:/) { split(L[i], f, " "); u = f[2] }
    if (L[i] ~ /^Suites:/) { m = split(L[i], f, " "); for (j = 2; j <= m; j++) if (f[j] == "bookworm") s = 1 }
  }
  if (u != "" && s) { print u; exit }
}')
if [[ -z $mirror && -f /etc/apt/sources.list ]]; then
  mirror=$(awk '$1 == "deb" { for (i = 2; i <= NF; i++) { if ($i ~ /^\[/) { while ($i !~ /\]$/) i++; continue }
    if ($(i + 1) == "bookworm") { print $i; exit } break } }' /etc/apt/sources.list)
fi
[[ -n $mirror ]] || fail "no bookworm mirror in /etc/apt/sources.list(.d); this test builds Debian bookworm images"
make_base_images() {
  local key tarball rootfs
  # The tarball is valid for this mirror and this apt configuration (copied into the image).
  key=$( (echo "$mirror minbase v1" && find /etc/apt/ -maxdepth 2 -type f \( -path '*/sources.list*' -o \
    -path '*/apt.conf.d/*' \) -print0 | sort -z | xargs -0 cat) | sha256sum | cut -c1-16)
  tarball=$CACHE/debian-bookworm-minbase-$key.tar
  if [[ ! -s $tarball ]]; then
    rootfs=$WORK/rootfs
    echo "container-test: debootstrap bookworm from $mirror"
    timeout 1200 debootstrap --variant=minbase bookworm "$rootfs" "$mirror" >"$WORK/debootstrap.log" 2>&1 ||
      { tail -20 "$WORK/debootstrap.log" >&2; fail "debootstrap"; }
    # apt inside the builds uses the host's sources (also -updates, -security) and apt settings.
    if compgen -G "/etc/apt/sources.list.d/*" >/dev/null; then
      rm -f "$rootfs/etc/apt/sources.list"
      cp -a /etc/apt/sources.list.d/. "$rootfs/etc/apt/sources.list.d/"
    fi
    [[ -f /etc/apt/sources.list ]] && cp /etc/apt/sources.list "$rootfs/etc/apt/sources.list"
    cp -a /etc/apt/apt.conf.d/. "$rootfs/etc/apt/apt.conf.d/"
    cp -a /etc/apt/trusted.gpg.d/. "$rootfs/etc/apt/trusted.gpg.d/" 2>/dev/null || true
    rm -rf "$rootfs"/var/cache/apt/archives/*.deb "$rootfs"/var/lib/apt/lists/*
    mkdir -p "$CACHE"
    rm -f "$CACHE"/debian-bookworm-minbase-*.tar # an older key: other mirror or apt config
    tar -C "$rootfs" --numeric-owner -cf "$tarball.tmp" . && mv "$tarball.tmp" "$tarball"
    rm -rf "$rootfs"
  fi
  podman import -q --change 'CMD ["bash"]' "$tarball" debian:bookworm >/dev/null
  # -slim as Debian's own: no documentation, manual pages or translations (dpkg path excludes); one
  # squashed layer, so that the deleted files are gone from the image.
  podman build -q --squash-all -t debian:bookworm-slim -f - "$WORK" >/dev/null <<'EOF'
FROM debian:bookworm
RUN printf '%s\n' 'path-exclude /usr/share/doc/*' 'path-include /usr/share/doc/*/copyright' \
      'path-exclude /usr/share/man/*' 'path-exclude /usr/share/info/*' 'path-exclude /usr/share/locale/*' \
      'path-include /usr/share/locale/locale.alias' > /etc/dpkg/dpkg.cfg.d/slim \
 && find /usr/share/doc -type f ! -name copyright -delete \
 && rm -rf /usr/share/man/* /usr/share/info/* && find /usr/share/locale -mindepth 1 -maxdepth 1 ! -name locale.alias -exec rm -rf {} +
EOF
}
if podman image exists debian:bookworm && podman image exists debian:bookworm-slim; then
  echo "container-test: base images present: $(podman image inspect --format '{{.Id}}' debian:bookworm | cut -c1-12)"
else
  make_base_images
fi
if ! podman image exists redis:7.0-bookworm; then
  # A STAND-IN for the official redis:7.0-bookworm (no registry here): Debian bookworm's redis-server 7.0,
  # run as user redis with /data as its directory like the official image.
  timeout 900 podman build -q --format docker -t redis:7.0-bookworm -f - "$WORK" >/dev/null <<'EOF'
FROM debian:bookworm-slim
LABEL org.lucent.stand-in="Debian's redis-server in place of the official redis image (container-test.sh)"
RUN apt-get update -qq && apt-get install -y -qq --no-install-recommends redis-server >/dev/null \
 && apt-get clean && rm -rf /var/lib/apt/lists/* && mkdir -p /data && chown redis:redis /data
USER redis
WORKDIR /data
VOLUME /data
EXPOSE 6379
CMD ["redis-server"]
EOF
fi
step "base images (debian, redis stand-in)"
if ((PREPARE_ONLY)); then
  echo "container-test: prepared (packages, base images)"
  exit 0
fi

# --- 3. the Lucent image -------------------------------------------------------------------------------------
build=(--format docker --layers -f deploy/Dockerfile -t lucent:latest)
if [[ -n $LUCENT_HOST_CCACHE && -d $LUCENT_HOST_CCACHE ]]; then
  build+=(-v "$LUCENT_HOST_CCACHE:/host-ccache" --build-arg CCACHE_DIR=/host-ccache)
  # ...with the host's locale variables, which ccache hashes (LANG=C.UTF-8 here: all 57 compiles missed
  # without it even with identical headers).
  host_locale=""
  for v in LANG LC_ALL LC_CTYPE LC_MESSAGES; do
    if [[ -n ${!v+x} ]]; then host_locale+="$v=${!v} "; fi
  done
  build+=(--build-arg "HOST_LOCALE=${host_locale% }")
fi
timeout 2400 podman build "${build[@]}" . >"$WORK/build.log" 2>&1 ||
  { tail -40 "$WORK/build.log" >&2; fail "podman build"; }
grep -E 'runtime packages:|Hits|Misses' "$WORK/build.log" | sed 's/^/container-test: build: /' || true
podman run --rm --entrypoint lucent lucent:latest --help >/dev/null || fail "lucent --help in the image"
podman run --rm lucent:latest --help >/dev/null || fail "lucentd --help in the image"
size=$(podman image inspect --format '{{.Size}}' lucent:latest)
echo "container-test: image lucent:latest $((size / 1000000)) MB"
step "build the Lucent image"

# --- the Docker API for docker-compose, and a health-check pump -------------------------------------------------
rm -f "$SOCK"
podman system service --time=0 "unix://$SOCK" >"$WORK/service.log" 2>&1 &
SERVICE_PID=$!
wait_for 30 "the podman API socket" curl -fs --unix-socket "$SOCK" -o /dev/null http://d/_ping
# No systemd here, so podman never runs health checks by itself: this loop stands in for its timers.
# Best effort, so without the script's ERR trap: `set -E` hands it to the loop's command substitutions,
# and a `podman ps` failing while a container is killed or removed printed a spurious "FAIL: line N".
(
  trap - ERR
  while sleep 2; do
    for c in $(podman ps --filter "label=com.docker.compose.project=$PROJECT" --format '{{.Names}}'); do
      podman healthcheck run "$c" >/dev/null 2>&1 || true
    done
  done
) &
PUMP_PID=$!

health() { podman inspect --format '{{.State.Health.Status}}' "$1" 2>/dev/null; }
wait_healthy() { # NAME SECONDS
  local deadline=$(($(date +%s) + $2))
  until [[ $(health "$1") == healthy ]]; do
    [[ $(podman inspect --format '{{.State.Status}}' "$1" 2>/dev/null) == running ]] ||
      fail "$1 is not running ($(podman inspect --format '{{.State.Status}} exit {{.State.ExitCode}}' "$1" 2>&1))"
    (($(date +%s) < deadline)) || fail "$1 not healthy after $2 s (health: $(health "$1"))"
    sleep 1
  done
}
# scene FILE WIDTH HEIGHT SPP: scenes/cornell.json at another size and sample count.
scene() {
  python3 - "$@" <<'EOF'
import json, sys
out, w, h, spp = sys.argv[1], int(sys.argv[2]), int(sys.argv[3]), int(sys.argv[4])
doc = json.load(open("scenes/cornell.json"))
doc["film"].update(width=w, height=h)
doc["render"]["spp"] = spp
json.dump(doc, open(out, "w"))
EOF
}
submit() { # URL FILE -> job id
  curl -fsS --max-time 30 -H 'Content-Type: application/json' --data-binary "@$2" "$1/v1/jobs" |
    python3 -c 'import json,sys; print(json.load(sys.stdin)["id"])'
}
field() { # URL ID PYEXPR(s) -> value
  curl -fsS --max-time 10 "$1/v1/jobs/$2" | python3 -c "import json,sys; s=json.load(sys.stdin); print($3)"
}
terminal() { [[ $(field "$1" "$2" 's["state"]') =~ ^(done|failed|cancelled)$ ]]; }
# check_png URL ID WIDTH HEIGHT: the final PNG decodes (OpenImageIO), has the film's size, is not black.
check_png() {
  local png=$WORK/$2.png info stats
  curl -fsS --max-time 30 -o "$png" "$1/v1/jobs/$2/image?format=png"
  info=$(oiiotool --info "$png") || fail "the PNG of job $2 does not decode"
  [[ $info =~ ([0-9]+)\ x\ +([0-9]+), && ${BASH_REMATCH[1]} == "$3" && ${BASH_REMATCH[2]} == "$4" ]] ||
    fail "PNG of job $2 is not $3 x $4: $info"
  stats=$(oiiotool "$png" --printstats) || fail "oiiotool --printstats on the PNG of job $2"
  python3 - "$stats" <<'EOF' || fail "the PNG of job $2 is black or empty"
import re, sys
stats = sys.argv[1]
def row(name):  # "Stats Avg: 79.27 59.34 25.54 (of 255)" -> RGB in [0, 1]
    m = re.search(name + r":\s*([\d.\s]+?)\s*(?:\(of (\d+)\))?\n", stats)
    return [float(x) / float(m.group(2) or 1) for x in m.group(1).split()[:3]]
avg, mx = row("Stats Avg"), row("Stats Max")
print(f"container-test: PNG mean RGB {[round(a, 3) for a in avg]}, max {[round(a, 3) for a in mx]}")
sys.exit(0 if min(avg) > 0.02 and max(mx) > 0.5 else 1)
EOF
  echo "container-test: PNG $3x$4, $(stat -c %s "$png") bytes"
}
step "podman API service"

# --- 4. single node ------------------------------------------------------------------------------------------
timeout 300 "${COMPOSE[@]}" up -d lucentd 2>&1 | sed 's/^/  compose: /'
((PIPESTATUS[0] == 0)) || fail "docker-compose up lucentd"
wait_healthy "${PROJECT}_lucentd_1" 120
step "single node: up and healthy"
scene "$WORK/single.json" 96 96 16
job=$(submit http://127.0.0.1:8080 "$WORK/single.json")
wait_for 180 "job $job on the single node" terminal http://127.0.0.1:8080 "$job"
[[ $(field http://127.0.0.1:8080 "$job" 's["state"]') == done ]] ||
  fail "single-node job $job: $(curl -s http://127.0.0.1:8080/v1/jobs/$job)"
check_png http://127.0.0.1:8080 "$job" 96 96
step "single node: job done, PNG checked"

# --- 5. scale profile ---------------------------------------------------------------------------------------
API=http://127.0.0.1:8081
REDIS=${PROJECT}_redis_1
# `up` blocks until Redis is healthy (depends_on: service_healthy); the pump makes it so.
timeout 300 "${COMPOSE[@]}" --profile scale up -d 2>&1 | sed 's/^/  compose: /'
((PIPESTATUS[0] == 0)) || fail "docker-compose --profile scale up"
wait_healthy "$REDIS" 60
wait_healthy "${PROJECT}_api_1" 120
mapfile -t workers < <(podman ps --filter "label=com.docker.compose.project=$PROJECT" \
  --filter "label=com.docker.compose.service=worker" --format '{{.Names}}' | sort)
((${#workers[@]} == 3)) || fail "expected 3 workers, found ${#workers[@]}: ${workers[*]}"
for w in "${workers[@]}"; do wait_healthy "$w" 60; done
step "scale: redis, api, 3 workers healthy"
# 256x256 (one tile, so whole-frame ranges), 1024 spp: 32 ranges of 32 spp, about 3 s each with three
# workers on these cores (the job 37 s here), so a kill found by holder() (a second of podman exec)
# lands mid-range. At 128x128 and 256 spp (0.15 s ranges) CI killed two workers just after their ranges
# committed and the third finished the job before a holder was seen again.
scene "$WORK/scale.json" 256 256 1024
job=$(submit "$API" "$WORK/scale.json")
# The worker container holding a claimed range of the job right now (consumer names are host-pid-random;
# a container's host name is its short id).
holder() {
  local pending name w
  pending=$(podman exec "$REDIS" redis-cli XPENDING lucent:q:0 workers - + 10 2>/dev/null) || return 1
  for name in $(awk 'NR % 4 == 2' <<<"$pending"); do
    for w in "${workers[@]}"; do
      if [[ $name == "$(podman inspect --format '{{.Config.Hostname}}' "$w")-"* ]]; then
        echo "$w $name"
        return 0
      fi
    done
  done
  return 1
}
killed=""
for attempt in 1 2 3 4 5; do
  wait_for 60 "a worker holding a range of job $job" holder >/dev/null
  read -r victim consumer < <(holder) || continue
  podman kill "$victim" >/dev/null
  # Still pending for the dead consumer: it was killed mid-range (else the range committed just before).
  if podman exec "$REDIS" redis-cli XPENDING lucent:q:0 workers - + 10 "$consumer" | grep -q .; then
    killed=$victim
    break
  fi
done
[[ -n $killed ]] || fail "could not kill a worker while it held a range of job $job"
echo "container-test: killed $killed (consumer $consumer) mid-range of job $job at $(field "$API" "$job" 's["progress"]["spp"]') spp"
# The range is reclaimed after visibility_ms (30 s by default) by another worker.
wait_for 300 "job $job after the kill" terminal "$API" "$job"
summary=$(field "$API" "$job" 's["state"], s["attempts"], s["progress"]["spp"]')
read -r state attempts spp <<<"$summary"
[[ $state == done ]] || fail "scale job $job after the kill: $(curl -s $API/v1/jobs/$job)"
((attempts >= 2)) || fail "job $job: attempts $attempts, expected the killed worker's range to be reclaimed"
((spp == 1024)) || fail "job $job: $spp spp, expected 1024"
echo "container-test: job $job done after the kill: $spp spp, attempts $attempts; $killed is now $(podman inspect --format '{{.State.Status}}' "$killed")"
check_png "$API" "$job" 256 256
step "scale: job done with a worker killed mid-range"
echo "container-test: PASS"
