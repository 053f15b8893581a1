apiVersion: v1
kind: Service
metadata:
  name: depth-server-metrics
  labels:
    app.kubernetes.io/name: depth-server
    app.kubernetes.io/component: metrics
spec:
  selector:
    app.kubernetes.io/name: depth-server
  ports:
    - name: metrics
      port: 9464
      targetPort: metrics
