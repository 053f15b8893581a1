# Inference is CPU bound on CPU nodes: scale on utilisation of the request.
apiVersion: autoscaling/v2
kind: HorizontalPodAutoscaler
metadata:
  name: depth-server
  labels:
    app.kubernetes.io/name: depth-server
spec:
  scaleTargetRef:
    apiVersion: apps/v1
    kind: Deployment
    name: depth-server
  minReplicas: 2
  maxReplicas: 10
  metrics:
    - type: Resource
      resource:
        name: cpu
        target:
          type: Utilization
          averageUtilization: 70
  behavior:
    scaleDown:
      stabilizationWindowSeconds: 300
