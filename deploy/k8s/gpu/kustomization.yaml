# GPU nodes: kubectl apply -k deploy/k8s/gpu. The image is the Dockerfile's
# CUDA variant (LIBTORCH_URL build argument); one GPU per replica, the NVIDIA
# runtime class, and scaling on in-flight work rather than CPU.
apiVersion: kustomize.config.k8s.io/v1beta1
kind: Kustomization
resources:
  - ../base
patches:
  - path: deployment-gpu.yaml
  - path: hpa-gpu.yaml
