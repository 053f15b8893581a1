#!/usr/bin/env bash
# Installs, builds, starts depth_server with its embedded default engine (SGBM)
# on a free local port, sends the Middlebury Aloe pair with depthctl, writes the
# outputs under demo_out/ and prints a one-line summary with the bad-2 error
# against the ground truth. Extra arguments go to depth_server (for example
# --stereo_weights=... --vfm_weights=... to serve the neural engine).
set -euo pipefail
cd "$(dirname "$0")/.."
# The demo needs the server and the client only; test.sh builds everything.
./scripts/setup.sh depth_server depthctl

BUILD_DIR=${BUILD_DIR:-build}
DATA=/usr/share/doc/opencv-doc/examples/data
OUT=demo_out
mkdir -p "$OUT"
log="$OUT/server.log"

"$BUILD_DIR/bin/depth_server" --host=127.0.0.1 --port=0 --metrics_port=0 "$@" >"$log" 2>&1 &
server_pid=$!
trap 'kill "$server_pid" 2>/dev/null || true' EXIT

port=""
for _ in $(seq 1 600); do
  port=$(sed -n 's/^depth_server listening on port \([0-9]*\).*/\1/p' "$log")
  [[ -n "$port" ]] && break
  kill -0 "$server_pid" 2>/dev/null || { cat "$log"; echo "demo: depth_server exited" >&2; exit 1; }
  sleep 0.1
done
[[ -n "$port" ]] || { cat "$log"; echo "demo: depth_server did not start" >&2; exit 1; }

"$BUILD_DIR/bin/depthctl" health --server="127.0.0.1:$port" >/dev/null
"$BUILD_DIR/bin/depthctl" stereo --server="127.0.0.1:$port" \
  --left="$DATA/aloeL.jpg" --right="$DATA/aloeR.jpg" --gt="$DATA/aloeGT.png" \
  --out_dir="$OUT" | tee "$OUT/summary.txt"

kill -TERM "$server_pid"
wait "$server_pid"
trap - EXIT
echo "demo: outputs in $OUT/ ($(ls "$OUT" | tr '\n' ' '))"
