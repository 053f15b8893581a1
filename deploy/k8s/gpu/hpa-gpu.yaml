# On GPU nodes the CPU idles while the GPU works: scale on the work waiting
# per replica instead (depth_inflight_requests summed per pod, served to the
# HPA by a metrics adapter such as prometheus-adapter).
apiVersion: autoscaling/v2
kind: HorizontalPodAutoscaler
metadata:
  name: depth-server
spec:
  metrics:
    - type: Pods
      pods:
        metric:
          name: depth_inflight_requests
        target:
          type: AverageValue
          averageValue: "8"
