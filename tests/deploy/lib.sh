# Shared by the deploy tests (bash): loopback ports, HTTP GET, bounded waits,
# metrics, and processes that are always cleaned up.

ALOE=/usr/share/doc/opencv-doc/examples/data

fail() {
  echo "FAIL: $*" >&2
  exit 1
}

# A command that stops a test under `set -e` says which one it was.
trap 'echo "FAIL: line $LINENO: \"$BASH_COMMAND\" exited $?" >&2' ERR

skip_unless_aloe() {
  if [[ ! -f $ALOE/aloeL.jpg ]]; then
    echo "SKIP: the Aloe pair (Debian's opencv-doc) is not installed"
    exit 0
  fi
}

# free_ports N: N distinct ports nothing listens on now (the kernel's picks,
# all bound at once, then closed).
free_ports() {
  python3 -c '
import socket, sys
sockets = [socket.socket() for _ in range(int(sys.argv[1]))]
for s in sockets:
    s.bind(("127.0.0.1", 0))
print(*(s.getsockname()[1] for s in sockets))' "$1"
}

# http_get PORT PATH: the response body, or nothing when the server is not up.
http_get() {
  local response
  { exec {fd}<>"/dev/tcp/127.0.0.1/$1"; } 2>/dev/null || return 1
  printf 'GET %s HTTP/1.0\r\nHost: 127.0.0.1\r\n\r\n' "$2" >&"$fd"
  response=$(cat <&"$fd")
  exec {fd}<&-
  printf '%s\n' "${response#*$'\r\n\r\n'}"
}

# metric_value PORT SERIES: the sum of the samples of SERIES (a name with
# label matchers as they appear in the text, e.g. 'depth_requests_total{code="OK"')
# on that server's /metrics; 0 when absent.
metric_value() {
  local body
  body=$(http_get "$1" /metrics) || body=$(sleep 0.5 && http_get "$1" /metrics) ||
    fail "no /metrics answer on port $1"
  awk -v series="$2" 'index($0, series) == 1 {sum += $NF} END {print sum + 0}' <<<"$body"
}

# wait_until SECONDS COMMAND...: retries COMMAND every 0.2 s until it succeeds.
wait_until() {
  local deadline=$((SECONDS + $1))
  shift
  until "$@"; do
    ((SECONDS < deadline)) || return 1
    sleep 0.2
  done
}

# start_process LOG COMMAND...: runs COMMAND in the background, output to LOG;
# sets STARTED_PID. Every started process is killed when the test exits.
STARTED_PIDS=()
start_process() {
  local log=$1
  shift
  "$@" >"$log" 2>&1 &
  STARTED_PID=$!
  STARTED_PIDS+=("$STARTED_PID")
}

stop_processes() {
  local pid
  for pid in "${STARTED_PIDS[@]}"; do kill -TERM "$pid" 2>/dev/null || true; done
  for pid in "${STARTED_PIDS[@]}"; do
    wait_until 10 eval "! kill -0 $pid 2>/dev/null" || kill -KILL "$pid" 2>/dev/null || true
    wait "$pid" 2>/dev/null || true
  done
  [[ -n ${TEST_TMP:-} ]] && rm -rf "$TEST_TMP"
}
trap stop_processes EXIT

TEST_TMP=$(mktemp -d)

# start_depth_server LOG PORT METRICS_PORT [FLAGS...]: an SGBM depth_server
# ($DEPTH_SERVER), waited for until it prints its ready line.
start_depth_server() {
  local log=$1 port=$2 metrics_port=$3
  shift 3
  start_process "$log" "$DEPTH_SERVER" --port="$port" --metrics_port="$metrics_port" \
    --stereo_threads=1 "$@"
  local pid=$STARTED_PID
  ready() { grep -q "depth_server listening" "$log" || ! kill -0 "$pid" 2>/dev/null; }
  wait_until 60 ready && grep -q "depth_server listening" "$log" || { cat "$log" >&2; fail "depth_server did not start"; }
}
