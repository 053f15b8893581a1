#!/usr/bin/env bash
# Installs every Debian package the project needs (idempotent, fast when all are
# present), then configures and builds into build/ (or $BUILD_DIR): the given
# CMake targets, or everything.
#   scripts/setup.sh [TARGET...]
set -euo pipefail
cd "$(dirname "$0")/.."

BUILD_DIR=${BUILD_DIR:-build}
# fuzz.sh and container_test.sh install their own tags.
./scripts/install_packages.sh build runtime test

# Debian's default BLAS alternative is the slow reference one: pick OpenBLAS.
for alt in libblas.so.3 liblapack.so.3; do
  cur=$(update-alternatives --query "${alt}-x86_64-linux-gnu" 2>/dev/null | awk '/^Value:/ {print $2}')
  if [[ -n "$cur" && "$cur" != *openblas* ]]; then
    target=$(update-alternatives --list "${alt}-x86_64-linux-gnu" | grep openblas | head -n 1)
    [[ -n "$target" ]] && update-alternatives --set "${alt}-x86_64-linux-gnu" "$target"
  fi
done

source scripts/ccache_env.sh
ccache --max-size=8G >/dev/null

if [[ ! -f "$BUILD_DIR/CMakeCache.txt" ]]; then
  cmake -S . -B "$BUILD_DIR" -DCMAKE_BUILD_TYPE=Release
fi
targets=()
for t in "$@"; do targets+=(--target "$t"); done
cmake --build "$BUILD_DIR" "${targets[@]}" -j"${BUILD_JOBS:-$(nproc)}"
