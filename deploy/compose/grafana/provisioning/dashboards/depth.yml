apiVersion: 1
providers:
  - name: depth
    type: file
    disableDeletion: true
    options:
      path: /var/lib/grafana/dashboards
