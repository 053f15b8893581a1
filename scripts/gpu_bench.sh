#!/usr/bin/env bash
# The GPU benchmark (issue: SA + DAv2-L at 512x512), for a machine with a CUDA
# PyTorch and no network: builds model/ and depth_model_bench against the
# LibTorch inside that PyTorch (-DDEPTH_BUILD_SERVICE=OFF: no gRPC or OpenCV
# needed), checks fp32 parity on the device when the seeded fixtures are
# given, then times Stereo Anywhere (seeded or random weights) and a randomly
# initialised Depth Anything v2 vitl in each precision. Prints key=value lines:
# the machine first (GPU, driver, CUDA and LibTorch versions), then each
# precision's figures prefixed with it (fp32_stereo_forward_ms=...). A failed
# parity check is reported (parity_ok=0) and the timings still run. Each
# precision's GPU memory peak is sampled with nvidia-smi beside them.
#
#   scripts/gpu_bench.sh [FIXTURE_DIR]    FIXTURE_DIR holds stereoanywhere_seeded.pth
#                                         and pipeline_shared.safetensors
# Environment: DEVICE (cuda), SIZE (512), ITERS (32), REPEATS (5), PRECISIONS
# ("fp32 fp16 bf16"), LIBTORCH_PREFIX (default: the python3 torch's),
# BUILD_DIR (build-gpu).
set -euo pipefail
cd "$(dirname "$0")/.."
FIXTURES=${1:-}
DEVICE=${DEVICE:-cuda}
SIZE=${SIZE:-512}
ITERS=${ITERS:-32}
REPEATS=${REPEATS:-5}
PRECISIONS=${PRECISIONS:-fp32 fp16 bf16}
BUILD_DIR=${BUILD_DIR:-build-gpu}
LIBTORCH_PREFIX=${LIBTORCH_PREFIX:-$(python3 -c 'import torch; print(torch.utils.cmake_prefix_path)')}

mkdir -p "$BUILD_DIR"
generator=()
command -v ninja >/dev/null && generator=(-G Ninja)
cmake -S . -B "$BUILD_DIR" "${generator[@]}" -DCMAKE_BUILD_TYPE=Release -DDEPTH_BUILD_SERVICE=OFF \
  -DCMAKE_PREFIX_PATH="$LIBTORCH_PREFIX" >"$BUILD_DIR/configure.log" 2>&1 ||
  { cat "$BUILD_DIR/configure.log"; exit 1; }
cmake --build "$BUILD_DIR" --target depth_model_bench -j"$(nproc)" >"$BUILD_DIR/build.log" 2>&1 ||
  { tail -50 "$BUILD_DIR/build.log"; exit 1; }
bench=$BUILD_DIR/bin/depth_model_bench

if command -v nvidia-smi >/dev/null; then
  nvidia-smi --query-gpu=name,driver_version,memory.total --format=csv,noheader |
    head -n 1 | awk -F', ' '{print "gpu=" $1; print "driver=" $2; print "gpu_memory=" $3}'
else
  echo "gpu=none (no nvidia-smi)"
fi
python3 -c 'import torch; print(f"libtorch={torch.__version__}\ncuda={torch.version.cuda}")'
echo "libtorch_prefix=$LIBTORCH_PREFIX"

stereo=()
if [ -n "$FIXTURES" ]; then
  stereo=(--stereo_weights="$FIXTURES/stereoanywhere_seeded.pth")
  echo "# fp32 parity on $DEVICE against the reference fixture"
  if "$bench" --device="$DEVICE" "${stereo[@]}" --height=64 --width=128 --iters=2 --repeats=1 \
    --parity_fixture="$FIXTURES/pipeline_shared.safetensors" | sed 's/^/parity_/'; then
    echo "parity_ok=1"
  else
    echo "parity_ok=0"
  fi
else
  echo "# no fixtures: parity skipped (carry ../shared/fixtures/stereoanywhere, 57 MB, and pass its path)"
fi

# gpu_memory_peak COMMAND...: runs it while sampling the GPU's used memory
# every 100 ms, then prints gpu_memory_peak_mib= (the process's
# CUDA context, weights and the caching allocator's reserved blocks; the
# host's peak is the bench's own *_peak_rss_mb). Without nvidia-smi, runs it.
gpu_memory_peak() {
  local samples status=0
  if ! command -v nvidia-smi >/dev/null; then "$@"; return; fi
  samples=$(mktemp)
  local ordinal=0
  [[ $DEVICE == cuda:* ]] && ordinal=${DEVICE#cuda:}
  nvidia-smi --query-gpu=memory.used --format=csv,noheader,nounits -i "$ordinal" -lms 100 \
    >"$samples" &
  local sampler=$!
  "$@" || status=$?
  kill "$sampler" 2>/dev/null; wait "$sampler" 2>/dev/null || true
  sort -n "$samples" | tail -n 1 | awk 'NF {print "gpu_memory_peak_mib=" $1}'
  rm -f "$samples"
  return $status
}

for precision in $PRECISIONS; do
  echo "# $precision: Stereo Anywhere ${SIZE}x${SIZE}, $ITERS iterations, + DAv2 vitl (random) at 518"
  gpu_memory_peak "$bench" --device="$DEVICE" --precision="$precision" "${stereo[@]}" \
    --height="$SIZE" --width="$SIZE" --iters="$ITERS" --repeats="$REPEATS" --vfm_encoder=vitl \
    --vfm_input_size=518 | sed "s/^\([a-z0-9_]*=\)/${precision}_\1/" |
    tee "$BUILD_DIR/$precision.txt"
  awk -F= -v p="$precision" '$1 == p "_stereo_forward_ms" {s = $2} $1 == p "_vfm_forward_ms" {v = $2}
    END {printf "%s_stereo_plus_vfm_ms=%.2f\n", p, s + v}' "$BUILD_DIR/$precision.txt"
done
