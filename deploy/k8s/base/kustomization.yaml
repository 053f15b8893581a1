# CPU deployment: kubectl apply -k deploy/k8s/base  (GPU nodes: deploy/k8s/gpu)
apiVersion: kustomize.config.k8s.io/v1beta1
kind: Kustomization
resources:
  - configmap.yaml
  - deployment.yaml
  - service-headless.yaml
  - service-metrics.yaml
  - hpa.yaml
  - servicemonitor.yaml  # needs the Prometheus Operator's CRDs
