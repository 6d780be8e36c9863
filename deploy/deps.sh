#!/usr/bin/env bash
# Installs the Debian packages Lucent builds, tests and runs with. Idempotent: when every package is
# already installed it does nothing (no apt-get update, no network).
set -euo pipefail

PACKAGES=(
  build-essential cmake pkg-config ninja-build
  libcpp-httplib-dev nlohmann-json3-dev libembree-dev libopenimageio-dev openimageio-tools libglm-dev
  catch2 libtbb-dev libsqlite3-dev libhiredis-dev redis-server zlib1g-dev
  libtinyobjloader-dev libtinygltf-dev libcli11-dev libstb-dev
  python3 python3-yaml curl ccache
)
# Extra packages for the full test suite (fuzzers, browser test, llvmpipe bench, public sample models
# that tests/import renders: assimp-testmodels ships Khronos glTF samples); LUCENT_DEPS=minimal skips them
# (e.g. a runtime-only install).
if [[ "${LUCENT_DEPS:-full}" != minimal ]]; then
  PACKAGES+=(clang libclang-rt-14-dev chromium libosmesa6-dev gnuplot-nox assimp-testmodels)
fi

# node and npm run the browser test (Playwright) and the OpenAPI validators (tests/openapi, from the npm
# registry). Asked for by command, not by package name: a machine may have them from another packaging
# (NodeSource's nodejs bundles npm and conflicts with Debian's npm package).
if [[ "${LUCENT_DEPS:-full}" != minimal ]] && ! { command -v node && command -v npm; } >/dev/null 2>&1; then
  PACKAGES+=(nodejs npm)
fi

missing=()
for p in "${PACKAGES[@]}"; do
  if ! dpkg-query -W -f='${Status}' "$p" 2>/dev/null | grep -q "install ok installed"; then
    missing+=("$p")
  fi
done

if ((${#missing[@]} == 0)); then
  exit 0
fi

SUDO=""
if [[ $(id -u) -ne 0 ]]; then SUDO="sudo"; fi
echo "deps.sh: installing ${missing[*]}" >&2
export DEBIAN_FRONTEND=noninteractive
$SUDO apt-get update -qq
$SUDO apt-get install -y -qq --no-install-recommends "${missing[@]}" >/dev/null
