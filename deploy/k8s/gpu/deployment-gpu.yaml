apiVersion: apps/v1
kind: Deployment
metadata:
  name: depth-server
spec:
  template:
    spec:
      # The NVIDIA container runtime (GPU Operator / nvidia-container-toolkit).
      runtimeClassName: nvidia
      tolerations:
        - key: nvidia.com/gpu
          operator: Exists
          effect: NoSchedule
      containers:
        - name: depth-server
          image: depth-server:cuda
          env:
            - name: DEVICE
              value: cuda
          resources:
            requests:
              cpu: "2"
              memory: 8Gi
              nvidia.com/gpu: 1
            limits:
              cpu: "4"
              memory: 12Gi
              nvidia.com/gpu: 1
