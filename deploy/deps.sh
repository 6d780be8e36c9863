#!/usr/bin/env bash
# Installs the Debian packages Lucent builds, tests and runs with. Idempotent: when every package is
# already installed it does nothing (no apt-get update, no network), unless LUCENT_DEPS_UPGRADE=1 (below).
set -euo pipefail

PACKAGES=(
  build-essential cmake pkg-config ninja-build
  libcpp-httplib-dev nlohmann-json3-dev libembree-dev libopenimageio-dev openimageio-tools libglm-dev
  catch2 libtbb-dev libsqlite3-dev libhiredis-dev redis-server zlib1g-dev libssl-dev
  libtinyobjloader-dev libtinygltf-dev libcli11-dev libstb-dev
  python3 python3-yaml curl ccache
)
# Extra packages for the full test suite (fuzzers, browser test, llvmpipe bench, public sample models
# that tests/import renders: assimp-testmodels ships Khronos glTF samples); LUCENT_DEPS=minimal skips them
# (e.g. a runtime-only install).
if [[ "${LUCENT_DEPS:-full}" != minimal ]]; then
  PACKAGES+=(clang libclang-rt-14-dev chromium libosmesa6-dev gnuplot-nox assimp-testmodels)
  # The Python client's install-and-pytest test (tests/python: a venv, an offline pip install built with
  # the system's setuptools and wheel), and the Blender add-on's headless test (tests/blender: Debian's
  # blender, whose glTF exporter needs numpy).
  PACKAGES+=(python3-venv python3-setuptools python3-wheel python3-pytest blender python3-numpy)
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

SUDO=""
if [[ $(id -u) -ne 0 ]]; then SUDO="sudo"; fi
export DEBIAN_FRONTEND=noninteractive
updated=0
if ((${#missing[@]} > 0)); then
  echo "deps.sh: installing ${missing[*]}" >&2
  $SUDO apt-get update -qq
  updated=1
  $SUDO apt-get install -y -qq --no-install-recommends "${missing[@]}" >/dev/null
fi

# LUCENT_DEPS_UPGRADE=1 (deploy/test.sh sets it when the container step will run): the installed
# compilers and header packages (gcc, g++, cpp, every *-dev) are brought to the mirror's current
# versions, the ones the freshly debootstrapped image of deploy/container-test.sh installs. The image
# build then compiles lucentd and lucent with the very headers the host build used and hits the
# compiler cache that build has just filled, instead of compiling all of it again inside the image
# (host and image differed in glibc's, the kernel's and OpenSSL's headers: pthread.h, linux/stddef.h...).
if [[ ${LUCENT_DEPS_UPGRADE:-0} == 1 ]]; then
  ((updated)) || $SUDO apt-get update -qq || true
  mapfile -t toolchain < <(dpkg-query -W -f='${Package} ${db:Status-Status}\n' |
    awk '$2 == "installed" && ($1 ~ /-dev$/ || $1 ~ /^(gcc|g\+\+|cpp)(-[0-9]+)?$/) { print $1 }')
  before=$(dpkg-query -W -f='${Package} ${Version}\n' "${toolchain[@]}" | md5sum)
  # Only a speed-up of the container step: a failure here is reported, not fatal.
  $SUDO apt-get install -y -qq --only-upgrade --no-install-recommends "${toolchain[@]}" >/dev/null ||
    echo "deps.sh: warning: upgrading the header packages failed; the image build will compile without the host's cache" >&2
  if [[ $(dpkg-query -W -f='${Package} ${Version}\n' "${toolchain[@]}" | md5sum) != "$before" ]]; then
    echo "deps.sh: upgraded the toolchain and header packages to the mirror's versions" >&2
  fi
fi
