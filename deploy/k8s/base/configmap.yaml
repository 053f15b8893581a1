# depth_server flags (an absl flag file, read through --flagfile): edit and
# roll the Deployment to change batching, pools or limits.
apiVersion: v1
kind: ConfigMap
metadata:
  name: depth-server-flags
  labels:
    app.kubernetes.io/name: depth-server
data:
  depth_server.flags: |
    --stereo_weights=/models/stereoanywhere_sceneflow.pth
    --vfm_weights=/models/depth_anything_v2_vitl.pth
    --max_queue_delay_us=2000
    --max_queue=64
    --stereo_workers=1
    --vfm_workers=1
    --drain_timeout_s=30
