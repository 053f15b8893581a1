#!/usr/bin/env bash
# Installs, builds, starts depth_server with its embedded default engine (SGBM)
# on a free local port, sends the Middlebury Aloe pair with depthctl, writes the
# outputs under demo_out/ and prints a one-line summary with bad-2 error.
set -euo pipefail
cd "$(dirname "$0")/.."
./scripts/setup.sh
echo "demo: the server and CLI are not built yet"
