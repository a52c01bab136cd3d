#!/usr/bin/env bash
# Idempotent set-up for a fresh Debian bookworm machine: installs every Debian package
# cofs needs (OpenBLAS included: the default reference BLAS is ~20x slower) and builds
# build/cofs. Usage: scripts/setup.sh [--no-build]
set -euo pipefail
cd "$(dirname "$0")/.."

PKGS=(
  build-essential cmake ninja-build ccache pkg-config git
  clang-14 libclang-rt-14-dev clang-format-14
  libtorch-dev libopenblas0-pthread libgloo-dev libgoogle-perftools-dev
  nlohmann-json3-dev libcli11-dev libspdlog-dev libfmt-dev
  libcpp-httplib-dev libcairo2-dev libyaml-cpp-dev
  zlib1g-dev libpng-dev libboost-dev libtinygltf-dev libtinyobjloader-dev
  googletest libgtest-dev libgmock-dev libbenchmark-dev
  python3-numpy python3-torch fonts-dejavu-core
  chromium
)

missing=()
for p in "${PKGS[@]}"; do
  dpkg-query -W -f='${Status}' "$p" 2>/dev/null | grep -q "install ok installed" || missing+=("$p")
done
# Node.js and npm: machines often carry NodeSource's nodejs, which bundles npm and
# conflicts with Debian's npm package; install Debian's pair only when no npm runs.
if ! command -v npm >/dev/null 2>&1; then
  command -v node >/dev/null 2>&1 || missing+=(nodejs)
  missing+=(npm)
fi
if [ "${#missing[@]}" -gt 0 ]; then
  echo "setup: installing ${missing[*]}" >&2
  SUDO=""; [ "$(id -u)" -ne 0 ] && SUDO=sudo
  $SUDO apt-get update -qq
  DEBIAN_FRONTEND=noninteractive $SUDO apt-get install -y -qq --no-install-recommends "${missing[@]}"
fi

# Torch must call OpenBLAS, not the reference BLAS: select it through alternatives.
for lib in libblas.so.3 liblapack.so.3; do
  alt=$(update-alternatives --list "${lib}-x86_64-linux-gnu" 2>/dev/null | grep -m1 openblas-pthread || true)
  [ -n "$alt" ] && update-alternatives --set "${lib}-x86_64-linux-gnu" "$alt" >/dev/null 2>&1 || true
done

# The editor's browser test drives Debian's chromium with playwright-core from npm (the
# locked version in tests/serve/e2e/package-lock.json; never `playwright install`).
if [ ! -d tests/serve/e2e/node_modules/playwright-core ]; then
  echo "setup: npm ci in tests/serve/e2e (playwright-core)" >&2
  (cd tests/serve/e2e && npm ci --no-audit --no-fund --loglevel=error)
fi

build=1
for a in "$@"; do
  case "$a" in
    --no-build) build=0 ;;
    *) echo "setup: unknown option $a" >&2; exit 2 ;;
  esac
done
[ "$build" -eq 1 ] || exit 0

cmake -S . -B build -G Ninja -DCMAKE_BUILD_TYPE=Release -DCMAKE_CXX_COMPILER_LAUNCHER=ccache
cmake --build build -j "$(nproc)"
echo "setup: built build/cofs ($(build/cofs --help >/dev/null 2>&1 && echo ok || echo FAILED))" >&2
