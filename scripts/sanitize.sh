#!/usr/bin/env bash
# Sanitizer runs (GCC): ASan + UBSan and TSan over the tests that
# tests/CMakeLists.txt lists for each mode (every test by default; the
# LibTorch-heavy ones opt out: they take minutes uninstrumented and would
# only exercise LibTorch); model/ itself is built uninstrumented (see
# DEPTH_SANITIZE_FLAGS in CMakeLists.txt). Builds only what the runs need.
#   scripts/sanitize.sh [asan|tsan]...   (default: both)
set -euo pipefail
cd "$(dirname "$0")/.."
MODES=("$@")
[ ${#MODES[@]} -gt 0 ] || MODES=(asan tsan)
JOBS=${BUILD_JOBS:-2}
./scripts/install_packages.sh build test sanitize
source scripts/ccache_env.sh

# configure_and_build DIR FLAGS MODE: the mode's tests and the binaries they
# start; prints nothing but errors.
configure_and_build() {
  local dir=$1 flags=$2 mode=$3
  cmake -S . -B "$dir" -DCMAKE_BUILD_TYPE=Release -DDEPTH_SANITIZE_FLAGS="$flags" >/dev/null
  cmake --build "$dir" --target "sanitize_${mode}_tests" depth_server depthctl -j"$JOBS" >/dev/null
}

# tests_of DIR MODE: the mode's test executables, as CMake listed them.
tests_of() { grep -v '^$' "$1/sanitize_$2_tests.txt"; }

# run_tests DIR TESTS...: runs each test executable, logs in DIR/sanitize-logs.
run_tests() {
  local dir=$1 failed=0
  shift
  mkdir -p "$dir/sanitize-logs"
  for t in "$@"; do
    if "$dir/tests/$t" >"$dir/sanitize-logs/$t.log" 2>&1; then
      echo "sanitize dir=$dir test=$t result=ok"
    else
      echo "sanitize dir=$dir test=$t result=FAILED (see $dir/sanitize-logs/$t.log)"
      grep -E "ERROR: |WARNING: ThreadSanitizer|runtime error|FAILED" "$dir/sanitize-logs/$t.log" | head -20
      failed=1
    fi
  done
  return $failed
}

# build_tsan_abseil: Debian's Abseil source package, its patches applied,
# built as shared libraries with -fsanitize=thread into a cache outside the
# clone (once per version); prints the directory holding the libraries.
build_tsan_abseil() {
  local version upstream cache src
  version=$(dpkg-query -W -f='${source:Version}' libabsl-dev)
  upstream=${version%%-*}
  cache=${XDG_CACHE_HOME:-$HOME/.cache}/depth-sanitize/abseil-$version-tsan
  if [ ! -f "$cache/done" ]; then
    rm -rf "$cache" && mkdir -p "$cache/download"
    local pool=http://deb.debian.org/debian/pool/main/a/abseil
    curl -fsSL -o "$cache/download/orig.tar.gz" "$pool/abseil_$upstream.orig.tar.gz"
    curl -fsSL -o "$cache/download/debian.tar.xz" "$pool/abseil_$version.debian.tar.xz"
    mkdir -p "$cache/src"
    tar xf "$cache/download/orig.tar.gz" -C "$cache/src" --strip-components=1
    tar xf "$cache/download/debian.tar.xz" -C "$cache/src"
    src=$cache/src
    while read -r p; do
      [ -n "$p" ] && patch -d "$src" -p1 -s <"$src/debian/patches/$p"
    done <"$src/debian/patches/series"
    cmake -S "$src" -B "$cache/build" -DCMAKE_BUILD_TYPE=RelWithDebInfo -DCMAKE_CXX_STANDARD=17 \
      -DBUILD_SHARED_LIBS=ON -DBUILD_TESTING=OFF -DCMAKE_CXX_FLAGS=-fsanitize=thread \
      -DCMAKE_SHARED_LINKER_FLAGS=-fsanitize=thread -DCMAKE_CXX_COMPILER_LAUNCHER=ccache >/dev/null
    cmake --build "$cache/build" -j"$JOBS" >&2
    mkdir -p "$cache/lib"
    find "$cache/build" -name 'libabsl_*.so*' -exec cp -P {} "$cache/lib/" \;
    touch "$cache/done"
  fi
  echo "$cache/lib"
}

status=0
for mode in "${MODES[@]}"; do
  case $mode in
    asan)
      configure_and_build build-asan "-fsanitize=address,undefined -fno-sanitize-recover=undefined" asan
      mapfile -t ASAN_TESTS < <(tests_of build-asan asan)
      # Leak checks on; the suppressions cover one-time allocations of
      # uninstrumented libraries (gRPC, protobuf, OpenCV, LibTorch). OpenCV's
      # gPhoto2 camera probe (libgphoto2 over libusb) leaks on every open of a
      # video file: that backend is off for these runs.
      OPENCV_VIDEOIO_PRIORITY_GPHOTO2=0 \
      ASAN_OPTIONS=${ASAN_OPTIONS:-detect_leaks=1:abort_on_error=0:strict_string_checks=1} \
      LSAN_OPTIONS=suppressions=$PWD/tests/hardening/lsan.supp:print_suppressions=0 \
      UBSAN_OPTIONS=print_stacktrace=1:halt_on_error=1 \
        run_tests build-asan "${ASAN_TESTS[@]}" || status=1
      ;;
    tsan)
      # absl::Mutex tells TSan about its locking only when Abseil itself is
      # built with TSan; Debian's is not, so every access guarded by an
      # absl::Mutex would be reported. The tests run against Debian's own
      # Abseil source rebuilt with TSan (same version, patches and ABI), which
      # replaces the system one for our code and for gRPC alike.
      tsan_abseil=$(build_tsan_abseil)
      # gRPC and protobuf stay Debian's (a TSan gRPC build is ~800
      # compilations, about 2 h here): reports whose every access runs
      # through gRPC's code are its hidden synchronisation; any other report
      # fails the run (tests/hardening/tsan_triage.py). exitcode=0 leaves
      # that verdict to the triage, also for the depth_server processes the
      # tests start.
      configure_and_build build-tsan "-fsanitize=thread" tsan
      mapfile -t TSAN_TESTS < <(tests_of build-tsan tsan)
      LD_LIBRARY_PATH=$tsan_abseil${LD_LIBRARY_PATH:+:$LD_LIBRARY_PATH} \
      TSAN_OPTIONS=${TSAN_OPTIONS:-halt_on_error=0:second_deadlock_stack=1}" exitcode=0 suppressions=$PWD/tests/hardening/tsan.supp" \
        run_tests build-tsan "${TSAN_TESTS[@]}" || status=1
      for t in "${TSAN_TESTS[@]}"; do
        log=build-tsan/sanitize-logs/$t
        verdict=ok
        python3 tests/hardening/tsan_triage.py "$log.log" >"$log.triage" ||
          { verdict="FAILED (see $log.triage)"; status=1; }
        echo "sanitize test=$t $(head -1 "$log.triage") triage=$verdict"
      done
      ;;
    *) echo "unknown mode $mode (asan, tsan)" >&2; exit 2 ;;
  esac
done
exit $status
