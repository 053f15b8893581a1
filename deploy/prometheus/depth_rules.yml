# Alerts on the depth service. `promtool check rules` and `promtool test rules`
# (tests/deploy/depth_rules_test.yml) run in CTest.
groups:
  - name: depth_service
    rules:
      - record: depth:request_errors:ratio_rate5m
        expr: |
          sum by (rpc) (rate(depth_requests_total{code!="OK"}[5m]))
            /
          sum by (rpc) (rate(depth_requests_total[5m]))

      - alert: DepthServerDown
        expr: up{job="depth_server"} == 0
        for: 1m
        labels:
          severity: critical
        annotations:
          summary: "depth_server {{ $labels.instance }} is not scraped"
          description: "Prometheus has not reached /metrics of {{ $labels.instance }} for a minute."

      - alert: DepthHighErrorRate
        expr: depth:request_errors:ratio_rate5m > 0.05
        for: 5m
        labels:
          severity: warning
        annotations:
          summary: "{{ $labels.rpc }} fails {{ $value | humanizePercentage }} of calls"
          description: "More than 5% of {{ $labels.rpc }} calls ended with a non-OK status over 5 minutes."

      - alert: DepthHighP99Latency
        expr: |
          histogram_quantile(0.99,
            sum by (rpc, le) (rate(depth_request_latency_seconds_bucket[5m]))) > 2
        for: 10m
        labels:
          severity: warning
        annotations:
          summary: "{{ $labels.rpc }} p99 latency is {{ $value | humanizeDuration }}"
          description: "The 99th percentile latency of {{ $labels.rpc }} stayed above 2 s for 10 minutes."

      # The queues hold --max_queue (64) requests per pool before answering
      # UNAVAILABLE: most of it in use, or requests already dropped, means the
      # replicas cannot keep up and the deployment should scale out.
      - alert: DepthQueueSaturated
        expr: max by (instance, pool) (depth_queue_depth) > 48
        for: 5m
        labels:
          severity: warning
        annotations:
          summary: "{{ $labels.pool }} queue of {{ $labels.instance }} holds {{ $value }} requests"
          description: "The {{ $labels.pool }} pool's queue is over 75% of its default capacity."

      - alert: DepthQueueDropping
        expr: sum by (instance) (rate(depth_queue_dropped_total[5m])) > 0.1
        for: 5m
        labels:
          severity: warning
        annotations:
          summary: "{{ $labels.instance }} drops {{ $value }} queued requests/s"
          description: "Queued requests expire or are cancelled before compute."
