#!/usr/bin/env bash
# Usage: venv_install_test.sh LUCENTD LUCENT REPO WORK_DIR
# The Python client as a user installs it: a fresh venv, `pip install ./client/python` with no package
# index (offline: the build uses the setuptools already on the machine), then its pytest suite
# (tests/python) run by the venv's interpreter, importing the installed copy, against a real lucentd.
set -euo pipefail
LUCENTD=$(realpath "$1") LUCENT=$(realpath "$2") REPO=$(realpath "$3") WORK=$4
# An interpreter with venv, ensurepip and pytest: Debian's python3-venv and python3-pytest (deploy/deps.sh).
PY=""
for cand in python3 /usr/bin/python3; do
  if command -v "$cand" >/dev/null && "$cand" -c 'import venv, ensurepip, pytest' 2>/dev/null; then PY=$cand; break; fi
done
if [[ -z "$PY" ]]; then
  echo "FAIL: no python3 with venv, ensurepip and pytest (install python3-venv python3-pytest: deploy/deps.sh)" >&2
  exit 1
fi
rm -rf "$WORK"
mkdir -p "$WORK"
# --system-site-packages: pytest comes from the system; lucent-client is installed into the venv.
"$PY" -m venv --system-site-packages "$WORK/venv"
export PIP_NO_INDEX=1 PIP_DISABLE_PIP_VERSION_CHECK=1 PIP_NO_CACHE_DIR=1 PIP_CONFIG_FILE=/dev/null
# A copy of the package folder, so the build leaves nothing in the source tree.
cp -r "$REPO/client/python" "$WORK/src"
rm -rf "$WORK/src/build" "$WORK/src"/*.egg-info
"$WORK/venv/bin/python" -m pip install -q "$WORK/src"
"$WORK/venv/bin/python" -m pip show lucent-client | sed -n '1,2p'
cd "$WORK"
LUCENT_CLIENT_INSTALLED=1 "$WORK/venv/bin/python" -m pytest -q -p no:cacheprovider "$REPO/tests/python" \
  --lucentd "$LUCENTD" --lucent "$LUCENT" --basetemp "$WORK/pytest"
