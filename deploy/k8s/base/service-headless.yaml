# Headless: DNS returns every ready pod, so clients balance per call with
# dns:///depth-server.<namespace>.svc.cluster.local:50051 and round_robin
# (a ClusterIP would pin each client's single HTTP/2 connection to one pod).
apiVersion: v1
kind: Service
metadata:
  name: depth-server
  labels:
    app.kubernetes.io/name: depth-server
spec:
  clusterIP: None
  selector:
    app.kubernetes.io/name: depth-server
  ports:
    - name: grpc
      port: 50051
      targetPort: grpc
