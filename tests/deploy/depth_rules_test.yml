# promtool test rules: the alerts of deploy/prometheus/depth_rules.yml fire on
# the series the server exports, and stay quiet on a healthy one.
rule_files:
  - ../../deploy/prometheus/depth_rules.yml

evaluation_interval: 1m

tests:
  - interval: 1m
    input_series:
      - series: 'up{job="depth_server", instance="a:9464"}'
        values: "1 1 0 0 0 0"
      - series: 'depth_requests_total{job="depth_server", instance="a:9464", rpc="EstimateStereo", code="OK"}'
        values: "0+60x20"
      - series: 'depth_requests_total{job="depth_server", instance="a:9464", rpc="EstimateStereo", code="UNAVAILABLE"}'
        values: "0+20x20"
      - series: 'depth_queue_depth{job="depth_server", instance="a:9464", pool="stereo"}'
        values: "60x20"
      - series: 'depth_queue_depth{job="depth_server", instance="a:9464", pool="vfm"}'
        values: "2x20"
    alert_rule_test:
      - eval_time: 5m
        alertname: DepthServerDown
        exp_alerts:
          - exp_labels: {severity: critical, job: depth_server, instance: "a:9464"}
            exp_annotations:
              summary: "depth_server a:9464 is not scraped"
              description: "Prometheus has not reached /metrics of a:9464 for a minute."
      - eval_time: 15m
        alertname: DepthHighErrorRate
        exp_alerts:
          - exp_labels: {severity: warning, rpc: EstimateStereo}
            exp_annotations:
              summary: "EstimateStereo fails 25% of calls"
              description: "More than 5% of EstimateStereo calls ended with a non-OK status over 5 minutes."
      - eval_time: 15m
        alertname: DepthQueueSaturated
        exp_alerts:
          - exp_labels: {severity: warning, instance: "a:9464", pool: stereo}
            exp_annotations:
              summary: "stereo queue of a:9464 holds 60 requests"
              description: "The stereo pool's queue is over 75% of its default capacity."
      - eval_time: 15m
        alertname: DepthHighP99Latency
        exp_alerts: []
