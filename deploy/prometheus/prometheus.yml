# Scrapes depth_server's /metrics. The targets are the compose service; the
# tests rewrite them to a loopback server (tests/deploy/prometheus_scrape_test.sh).
global:
  scrape_interval: 15s
  evaluation_interval: 15s

rule_files:
  - depth_rules.yml

scrape_configs:
  - job_name: depth_server
    scrape_interval: 5s
    metrics_path: /metrics
    static_configs:
      - targets: ["depth-server:9464"]
