#!/usr/bin/env bash
# Scaling out: a round_robin depthctl bench over three loopback depth_server
# replicas reaches every one of them, and keeps succeeding when one is killed.
#   replicas_test.sh DEPTH_SERVER DEPTHCTL SOURCE_DIR
set -euo pipefail
DEPTH_SERVER=$1 DEPTHCTL=$2 SOURCE_DIR=$3
source "$SOURCE_DIR/tests/deploy/lib.sh"
skip_unless_aloe

ok_requests='depth_requests_total{code="OK",model="default",priority="normal",rpc="EstimateStereo"}'
read -r -a free < <(free_ports 6)
ports=("${free[@]:0:3}") metrics_ports=("${free[@]:3:3}") pids=()
for i in 0 1 2; do
  start_depth_server "$TEST_TMP/server$i.log" "${ports[i]}" "${metrics_ports[i]}"
  pids+=("$STARTED_PID")
done
targets=$(printf '127.0.0.1:%s,' "${ports[@]}")

# The 640x480 calibration pair keeps calls short (SGBM on Aloe takes seconds
# on a loaded machine); a fixed request count (not a duration) leaves most of
# the run after the kill, however long the replicas took to be reached.
start_process "$TEST_TMP/bench.log" "$DEPTHCTL" bench --server="ipv4:${targets%,}" \
  --left="$ALOE/left01.jpg" --right="$ALOE/right01.jpg" --concurrency=3 --requests=150
bench_pid=$STARTED_PID

all_served() {
  local m
  for m in "${metrics_ports[@]}"; do
    (($(metric_value "$m" "$ok_requests") > 0)) || return 1
  done
}
wait_until 120 all_served || fail "round_robin did not reach every replica"

kill -KILL "${pids[2]}"
before=()
for i in 0 1; do before+=("$(metric_value "${metrics_ports[i]}" "$ok_requests")"); done

wait "$bench_pid" || { cat "$TEST_TMP/bench.log" >&2; fail "depthctl bench failed"; }
cat "$TEST_TMP/bench.log"
report=$(grep -o 'requests=[0-9]* errors=[0-9]*' "$TEST_TMP/bench.log") || fail "no bench report"
[[ $report == *" errors=0" ]] || fail "calls failed after a replica was killed: $report"
for i in 0 1; do
  after=$(metric_value "${metrics_ports[i]}" "$ok_requests")
  ((after > before[i])) || fail "replica $i served nothing after the kill ($after)"
done
echo "PASS: $report over 3 replicas, one killed mid-run"
