#!/usr/bin/env bash
# Installs every Debian package the project needs (idempotent, fast when all are
# present), then configures and builds into build/ (or $BUILD_DIR).
set -euo pipefail
cd "$(dirname "$0")/.."

BUILD_DIR=${BUILD_DIR:-build}
# build, runtime and test packages; container_test.sh installs its own.
mapfile -t packages < <(awk '$1 == "build" || $1 == "runtime" || $1 == "test" {print $2}' scripts/packages.txt)

missing=()
for p in "${packages[@]}"; do
  dpkg-query -W -f='${Status}' "$p" 2>/dev/null | grep -q "install ok installed" || missing+=("$p")
done
if ((${#missing[@]})); then
  echo "setup: installing ${missing[*]}"
  SUDO=""
  [[ $(id -u) -ne 0 ]] && SUDO=sudo
  $SUDO apt-get update -qq
  DEBIAN_FRONTEND=noninteractive $SUDO apt-get install -y -q --no-install-recommends "${missing[@]}"
fi

# Debian's default BLAS alternative is the slow reference one: pick OpenBLAS.
for alt in libblas.so.3 liblapack.so.3; do
  cur=$(update-alternatives --query "${alt}-x86_64-linux-gnu" 2>/dev/null | awk '/^Value:/ {print $2}')
  if [[ -n "$cur" && "$cur" != *openblas* ]]; then
    target=$(update-alternatives --list "${alt}-x86_64-linux-gnu" | grep openblas | head -n 1)
    [[ -n "$target" ]] && update-alternatives --set "${alt}-x86_64-linux-gnu" "$target"
  fi
done

export CCACHE_DIR=${CCACHE_DIR:-$HOME/.cache/ccache}
# Paths relative to the clone, so every fresh clone (CI) hits the same cache.
export CCACHE_BASEDIR=$PWD
mkdir -p "$CCACHE_DIR"
ccache --max-size=8G >/dev/null

if [[ ! -f "$BUILD_DIR/CMakeCache.txt" ]]; then
  cmake -S . -B "$BUILD_DIR" -DCMAKE_BUILD_TYPE=Release
fi
cmake --build "$BUILD_DIR" -j"${BUILD_JOBS:-$(nproc)}"
