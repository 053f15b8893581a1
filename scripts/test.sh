#!/usr/bin/env bash
# Installs, builds and runs every test. Non-zero exit on any failure.
set -euo pipefail
cd "$(dirname "$0")/.."
./scripts/setup.sh
BUILD_DIR=${BUILD_DIR:-build}
ctest --test-dir "$BUILD_DIR" --output-on-failure --timeout 1500 -j"${TEST_JOBS:-2}"
