#!/usr/bin/env bash
# Builds the libFuzzer targets of fuzz/ with clang (ASan + UBSan) and runs each
# for FUZZ_SECONDS (default 5: a CI smoke run; e.g. FUZZ_SECONDS=600 for a
# longer run). An input running longer than FUZZ_TIMEOUT_S (default 3) counts
# as a finding too (a slow input, e.g. a JPEG scan bomb). New corpus entries
# stay in the build dir; crashes and slow inputs are written there as
# <target>-crash-* and <target>-timeout-*. Non-zero exit on any finding.
#   scripts/fuzz.sh [target ...]
set -euo pipefail
cd "$(dirname "$0")/.."
BUILD_DIR=${FUZZ_BUILD_DIR:-build-fuzz}
FUZZ_SECONDS=${FUZZ_SECONDS:-5}
FUZZ_TIMEOUT_S=${FUZZ_TIMEOUT_S:-3}
TARGETS=("$@")
[ ${#TARGETS[@]} -gt 0 ] || TARGETS=(decode_image_fuzzer stereo_request_fuzzer torch_checkpoint_fuzzer safetensors_fuzzer)

./scripts/install_packages.sh fuzz

source scripts/ccache_env.sh
cmake -S . -B "$BUILD_DIR" -DCMAKE_BUILD_TYPE=RelWithDebInfo \
  -DCMAKE_C_COMPILER=clang-14 -DCMAKE_CXX_COMPILER=clang++-14 \
  -DCMAKE_CXX_FLAGS="-fsanitize=address,undefined,fuzzer-no-link -fno-sanitize-recover=undefined -fno-omit-frame-pointer -DFUZZING_BUILD_MODE_UNSAFE_FOR_PRODUCTION" \
  -DDEPTH_BUILD_FUZZERS=ON -DDEPTH_BUILD_TESTS=OFF >/dev/null
cmake --build "$BUILD_DIR" --target "${TARGETS[@]}" -j"${BUILD_JOBS:-2}"

# LibTorch and OpenCV are not instrumented: their allocations at exit are not ours.
export ASAN_OPTIONS=${ASAN_OPTIONS:-detect_leaks=0}
export UBSAN_OPTIONS=${UBSAN_OPTIONS:-print_stacktrace=1}
status=0
for target in "${TARGETS[@]}"; do
  work="$BUILD_DIR/fuzz/corpus_$target"
  mkdir -p "$work"
  log="$BUILD_DIR/fuzz/$target.log"
  if "$BUILD_DIR/fuzz/$target" -max_total_time="$FUZZ_SECONDS" -timeout="$FUZZ_TIMEOUT_S" -rss_limit_mb=4096 \
      -print_final_stats=1 -artifact_prefix="$BUILD_DIR/fuzz/$target-" \
      "$work" "fuzz/corpus/$target" >"$log" 2>&1; then
    execs=$(grep -oE 'stat::number_of_executed_units: *[0-9]+' "$log" | grep -oE '[0-9]+$' || echo 0)
    echo "fuzz target=$target seconds=$FUZZ_SECONDS execs=$execs result=ok"
  else
    finding=CRASH
    grep -q 'ERROR: libFuzzer: timeout' "$log" && finding=SLOW
    echo "fuzz target=$target result=$finding (see $log)"
    tail -40 "$log"
    status=1
  fi
done
exit $status
