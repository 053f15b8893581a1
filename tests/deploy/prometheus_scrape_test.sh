#!/usr/bin/env bash
# Debian's prometheus, run with deploy/prometheus/prometheus.yml (its target
# rewritten to a loopback depth_server), scrapes the server: the target is up
# and depth_requests_total counts a depthctl request.
#   prometheus_scrape_test.sh DEPTH_SERVER DEPTHCTL SOURCE_DIR
set -euo pipefail
DEPTH_SERVER=$1 DEPTHCTL=$2 SOURCE_DIR=$3
source "$SOURCE_DIR/tests/deploy/lib.sh"
skip_unless_aloe
command -v prometheus >/dev/null || fail "prometheus is not installed (scripts/packages.txt, tag test)"

read -r port metrics_port prometheus_port < <(free_ports 3)
start_depth_server "$TEST_TMP/server.log" "$port" "$metrics_port"

# The project's config and rules, scraping this server every second.
mkdir "$TEST_TMP/config"
cp "$SOURCE_DIR/deploy/prometheus/depth_rules.yml" "$TEST_TMP/config/"
sed -e "s/\"depth-server:9464\"/\"127.0.0.1:$metrics_port\"/" -e 's/scrape_interval: 5s/scrape_interval: 1s/' \
  "$SOURCE_DIR/deploy/prometheus/prometheus.yml" >"$TEST_TMP/config/prometheus.yml"
grep -q "127.0.0.1:$metrics_port" "$TEST_TMP/config/prometheus.yml" || fail "scrape target not found in prometheus.yml"

start_process "$TEST_TMP/prometheus.log" prometheus \
  --config.file="$TEST_TMP/config/prometheus.yml" --storage.tsdb.path="$TEST_TMP/data" \
  --web.listen-address="127.0.0.1:$prometheus_port"

target_up() {
  http_get "$prometheus_port" /api/v1/targets | grep -q "\"scrapeUrl\":\"http://127.0.0.1:$metrics_port/metrics\".*\"health\":\"up\""
}
wait_until 60 target_up || { cat "$TEST_TMP/prometheus.log" >&2; fail "the depth_server target never came up"; }

"$DEPTHCTL" stereo --server="127.0.0.1:$port" --left="$ALOE/aloeL.jpg" --right="$ALOE/aloeR.jpg" \
  --out_dir="$TEST_TMP/out" >/dev/null || fail "depthctl stereo failed"

# depth_requests_total{rpc="EstimateStereo",code="OK"}
query='/api/v1/query?query=depth_requests_total%7Brpc%3D%22EstimateStereo%22%2Ccode%3D%22OK%22%7D'
stereo_ok_scraped() {
  http_get "$prometheus_port" "$query" | grep -q '"value":\[[0-9.]*,"1"\]'
}
wait_until 30 stereo_ok_scraped || {
  http_get "$prometheus_port" "$query" >&2
  fail "Prometheus never saw the EstimateStereo request"
}
echo "PASS: Prometheus scraped the request"
