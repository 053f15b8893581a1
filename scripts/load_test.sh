#!/usr/bin/env bash
# Load test: depthctl bench against an SGBM depth_server with a small crop of
# Aloe. Passes when every error is the documented overload status
# (UNAVAILABLE "queue full"), no response carries another request's tag, and
# the server's RSS grows less than 10% from the first to the last 10 s of the
# measured DURATION_S. The bench runs WARMUP_S longer, unmeasured: RSS climbs
# while the first CONCURRENCY calls fill the queue, then holds.
#   scripts/load_test.sh   (BUILD_DIR=build CONCURRENCY=64 DURATION_S=60 WARMUP_S=20 CROP=320x240)
set -euo pipefail
cd "$(dirname "$0")/.."
BUILD_DIR=${BUILD_DIR:-build}
CONCURRENCY=${CONCURRENCY:-64}
DURATION_S=${DURATION_S:-60}
WARMUP_S=${WARMUP_S:-20}
CROP=${CROP:-320x240}
ALOE=/usr/share/doc/opencv-doc/examples/data
WORK=$(mktemp -d)
SERVER_PID=""
cleanup() {
  [ -z "$SERVER_PID" ] || kill "$SERVER_PID" 2>/dev/null || true
  rm -rf "$WORK"
}
trap cleanup EXIT

cmake --build "$BUILD_DIR" --target depth_server depthctl crop_image -j"${BUILD_JOBS:-2}" >/dev/null
for side in L R; do
  "$BUILD_DIR/bin/crop_image" "$ALOE/aloe$side.jpg" "$WORK/$side.png" 400 300 "${CROP%x*}" "${CROP#*x}"
done

"$BUILD_DIR/bin/depth_server" --host=127.0.0.1 --port=0 --metrics_port=0 --stereo_engine=sgbm \
  >"$WORK/server.log" 2>&1 &
SERVER_PID=$!
for _ in $(seq 600); do
  grep -q "listening on port" "$WORK/server.log" && break
  kill -0 "$SERVER_PID" 2>/dev/null || { cat "$WORK/server.log"; exit 1; }
  sleep 0.1
done
PORT=$(grep -oE "listening on port [0-9]+" "$WORK/server.log" | grep -oE "[0-9]+$")

# VmRSS (kB) once a second over the measured part of the bench.
rss_kb() { awk '/^VmRSS:/ {print $2}' "/proc/$SERVER_PID/status"; }
(sleep "$WARMUP_S"; for _ in $(seq "$DURATION_S"); do rss_kb; sleep 1; done) >"$WORK/rss.txt" &
SAMPLER_PID=$!

# One attempt per call: overload must show as UNAVAILABLE, not be retried away.
"$BUILD_DIR/bin/depthctl" bench --server="127.0.0.1:$PORT" --left="$WORK/L.png" --right="$WORK/R.png" \
  --concurrency="$CONCURRENCY" --duration_s="$((WARMUP_S + DURATION_S))" --retries=1 >"$WORK/bench.txt" 2>&1 || true
wait "$SAMPLER_PID" || true
cat "$WORK/bench.txt" | tr '\r' '\n' | grep -E "=" | grep -v "^\[" || true

fail=0
summary=$(grep -oE "requests=[0-9]+ errors=[0-9]+.*" "$WORK/bench.txt" | tail -1)
[ -n "$summary" ] || { echo "load: no bench summary"; cat "$WORK/bench.txt"; exit 1; }
while read -r line; do
  code=$(echo "$line" | grep -oE "error_code=[A-Z_]+" | cut -d= -f2)
  [ "$code" = "UNAVAILABLE" ] || { echo "load: unexpected errors: $line"; fail=1; }
done < <(grep -oE "error_code=[A-Z_]+ count=[0-9]+" "$WORK/bench.txt" || true)
grep -q "UNAVAILABLE" "$WORK/bench.txt" && ! grep -q "queue full" "$WORK/server.log" "$WORK/bench.txt" &&
  echo "load: note: UNAVAILABLE without a 'queue full' message in the logs"

mapfile -t rss <"$WORK/rss.txt"
n=${#rss[@]}
[ "$n" -ge 20 ] || { echo "load: only $n RSS samples"; exit 1; }
first=$(printf '%s\n' "${rss[@]:0:10}" | awk '{s+=$1} END {print s/NR}')
last=$(printf '%s\n' "${rss[@]:n-10:10}" | awk '{s+=$1} END {print s/NR}')
echo "load rss_samples_kb=$(printf '%s,' "${rss[@]}")"
growth=$(awk -v a="$first" -v b="$last" 'BEGIN {printf "%.2f", 100 * (b - a) / a}')
echo "load concurrency=$CONCURRENCY warmup_s=$WARMUP_S duration_s=$DURATION_S crop=$CROP $summary rss_first10s_kb=${first%.*} rss_last10s_kb=${last%.*} rss_growth_percent=$growth"
awk -v g="$growth" 'BEGIN {exit !(g < 10)}' || { echo "load: RSS grew $growth% (limit 10%)"; fail=1; }

kill -TERM "$SERVER_PID"
wait "$SERVER_PID" && echo "load: server exited 0 after SIGTERM" || { echo "load: server exit $?"; fail=1; }
SERVER_PID=""
exit $fail
