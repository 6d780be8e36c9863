#!/usr/bin/env bash
# Times `.ci/run` as a fresh CI machine would run it: a clean clone of HEAD, an empty compiler cache,
# no podman images and no debootstrap tarball (the Debian packages stay installed). Prints the step
# timings of deploy/test.sh and the total. Destructive for the machine's container state: it removes
# every podman container and image and the cached debootstrap tarball. Root (the container step).
#   tests/bench/ci/fresh_ci.sh [CLONE_DIR]      (default /tmp/lucent-fresh-ci; ≈ 35 min on 2 cores)
set -uo pipefail
src=$(git -C "$(dirname "$0")" rev-parse --show-toplevel)
clone=${1:-/tmp/lucent-fresh-ci}
rm -rf "$clone" "$clone.ccache"
git clone -q "$src" "$clone"
podman rm -a -f >/dev/null 2>&1
podman rmi -a -f >/dev/null 2>&1
podman system prune -a -f --volumes >/dev/null 2>&1
rm -f /var/cache/lucent-containers/*.tar
export CCACHE_DIR=$clone.ccache CI=true
cd "$clone"
start=$(date +%s)
bash .ci/run 2>&1 | tee "$clone.log" | grep -E '^(test\.sh|sanitize\.sh|fuzz\.sh|container-test): |^lucent: '
rc=${PIPESTATUS[0]}
echo "fresh_ci: exit $rc, total $(($(date +%s) - start)) s (log: $clone.log)"
exit "$rc"
