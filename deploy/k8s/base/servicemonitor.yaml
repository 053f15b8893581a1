# Prometheus Operator: scrapes every pod behind depth-server-metrics (with
# the alert rules of deploy/prometheus/depth_rules.yml as a PrometheusRule).
apiVersion: monitoring.coreos.com/v1
kind: ServiceMonitor
metadata:
  name: depth-server
  labels:
    app.kubernetes.io/name: depth-server
spec:
  selector:
    matchLabels:
      app.kubernetes.io/name: depth-server
      app.kubernetes.io/component: metrics
  endpoints:
    - port: metrics
      path: /metrics
      interval: 15s
