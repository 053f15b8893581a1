#!/usr/bin/env bash
# depth_model_bench's in-run parity check passes with the seeded fixtures (a
# tiny, quick configuration: this checks the benchmark, it does not time it).
#   model_bench_parity_test.sh DEPTH_MODEL_BENCH SOURCE_DIR
set -euo pipefail
BENCH=$1 FIXTURES=$2/../shared/fixtures/stereoanywhere
if [[ ! -f $FIXTURES/pipeline_shared.safetensors ]]; then
  echo "SKIP: ../shared/fixtures/stereoanywhere is absent (a fresh clone)"
  exit 77  # SKIP_RETURN_CODE: ctest reports Skipped
fi
out=$("$BENCH" --stereo_weights="$FIXTURES/stereoanywhere_seeded.pth" \
  --vfm_weights="$FIXTURES/depth_anything_v2_vits_seeded.pth" --vfm_input_size=70 \
  --height=64 --width=96 --iters=2 --repeats=1 --threads=2 \
  --parity_fixture="$FIXTURES/pipeline_shared.safetensors") || status=$?
echo "$out"
((${status:-0} == 0)) || { echo "FAIL: depth_model_bench exited $status" >&2; exit 1; }
for key in stereo_forward_ms vfm_forward_ms pair_forward_ms vfm_stage_attention_ms vfm_stage_head_ms \
    stereo_parity_disparity_max_abs vfm_parity_mono_left_max_abs; do
  grep -q "^$key=" <<<"$out" || { echo "FAIL: no $key= line" >&2; exit 1; }
done
# The stage-by-stage forward computes what PredictRaw does.
awk -F= '$1 == "vfm_stages_vs_forward_max_abs" { found = 1; bad = $2 + 0 > 1e-6 }
         END { exit !found || bad }' <<<"$out" || { echo "FAIL: staged VFM differs from PredictRaw" >&2; exit 1; }
grep -qx "parity_ok=1" <<<"$out" || { echo "FAIL: parity_ok is not 1" >&2; exit 1; }
