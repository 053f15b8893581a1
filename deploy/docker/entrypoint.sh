#!/bin/sh
# Maps the container's environment to depth_server flags; extra arguments are
# passed through (e.g. --max_batch_size=8). Weights live under /models.
set -eu
set -- --host="${HOST:-0.0.0.0}" --port="${PORT:-50051}" --metrics_port="${METRICS_PORT:-9464}" \
  --device="${DEVICE:-cpu}" "$@"
[ -n "${STEREO_WEIGHTS:-}" ] && set -- --stereo_weights="$STEREO_WEIGHTS" "$@"
[ -n "${VFM_WEIGHTS:-}" ] && set -- --vfm_weights="$VFM_WEIGHTS" "$@"
[ -n "${VFM_TORCHSCRIPT:-}" ] && set -- --vfm_torchscript="$VFM_TORCHSCRIPT" "$@"
# A model repository (README "Model repository") replaces the three above.
[ -n "${MODEL_REPOSITORY:-}" ] && set -- --model_repository="$MODEL_REPOSITORY" "$@"
[ -n "${DEFAULT_MODEL:-}" ] && set -- --default_model="$DEFAULT_MODEL" "$@"
exec depth_server "$@"
