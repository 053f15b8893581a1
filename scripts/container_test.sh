#!/usr/bin/env bash
# Builds the container image (Dockerfile target "prebuilt": the host's
# $BUILD_DIR/bin binaries on the runtime stage), runs depth_server inside it
# and checks health, one stereo request on the Aloe pair and /metrics from the
# host's depthctl. No Docker engine needed: buildah with chroot isolation on a
# debootstrapped debian:bookworm base, cached in $DEPTH_CONTAINER_CACHE.
#
#   scripts/container_test.sh --check   # installs the "container" packages;
#                                       # exit 0 when buildah can run the test
#   scripts/container_test.sh           # the test; non-zero on any failure
set -euo pipefail
cd "$(dirname "$0")/.."

BUILD_DIR=${BUILD_DIR:-build}
CACHE_DIR=${DEPTH_CONTAINER_CACHE:-$HOME/.cache/depth-container}
BASE_IMAGE=debian:bookworm
IMAGE=localhost/depth-server:test
ALOE=/usr/share/doc/opencv-doc/examples/data

log() { echo "container_test: $*"; }

if [[ ${1:-} == --check ]]; then
  ./scripts/install_packages.sh container >&2 || true
  command -v buildah >/dev/null && command -v podman >/dev/null && command -v debootstrap >/dev/null
  exit
fi

start=$(date +%s)
for b in depth_server depthctl; do
  [[ -x $BUILD_DIR/bin/$b ]] || { log "missing $BUILD_DIR/bin/$b (build it first)"; exit 1; }
done
[[ -f $ALOE/aloeL.jpg ]] || { log "missing the Aloe pair (opencv-doc)"; exit 1; }

# The base image: a minimal bookworm root filesystem, bootstrapped once.
mkdir -p "$CACHE_DIR"
if ! podman image exists "$BASE_IMAGE"; then
  if [[ ! -f $CACHE_DIR/bookworm-minbase.tar ]]; then
    log "bootstrapping $BASE_IMAGE into $CACHE_DIR"
    rootfs=$(mktemp -d "$CACHE_DIR/rootfs.XXXXXX")
    debootstrap --variant=minbase bookworm "$rootfs" >"$CACHE_DIR/debootstrap.log"
    tar -C "$rootfs" -cf "$CACHE_DIR/bookworm-minbase.tar.tmp" .
    mv "$CACHE_DIR/bookworm-minbase.tar.tmp" "$CACHE_DIR/bookworm-minbase.tar"
    rm -rf "$rootfs"
  fi
  podman import "$CACHE_DIR/bookworm-minbase.tar" "$BASE_IMAGE" >/dev/null
fi

# --layers keeps the runtime packages' layer between runs.
prebuilt_bin=$(realpath --relative-to=. "$BUILD_DIR/bin")
log "building $IMAGE (target prebuilt, binaries from $prebuilt_bin)"
buildah bud --isolation chroot --network host --layers --pull=never --format docker \
  --target prebuilt --build-arg PREBUILT_BIN="$prebuilt_bin" -t "$IMAGE" . >"$CACHE_DIR/build.log" 2>&1 ||
  { tail -n 40 "$CACHE_DIR/build.log"; exit 1; }
build_done=$(date +%s)

free_port() {
  python3 -c 'import socket; s = socket.socket(); s.bind(("127.0.0.1", 0)); print(s.getsockname()[1])'
}
port=$(free_port)
metrics_port=$(free_port)
work=$(mktemp -d)
container=$(buildah from --pull=never "$IMAGE")
server_pid=""

descendants() {
  local child
  for child in $(ps -o pid= --ppid "$1"); do
    descendants "$child"
    echo "$child"
  done
}
cleanup() {
  if [[ -n $server_pid ]]; then
    local pids
    pids=$(descendants "$server_pid")
    kill -TERM $pids "$server_pid" 2>/dev/null || true
    for _ in $(seq 50); do kill -0 "$server_pid" 2>/dev/null || break; sleep 0.2; done
    kill -KILL $pids "$server_pid" 2>/dev/null || true
    wait "$server_pid" 2>/dev/null || true
  fi
  buildah rm "$container" >/dev/null || true
  rm -rf "$work"
}
trap cleanup EXIT

[[ $(buildah run --isolation chroot "$container" -- id -u) != 0 ]] || { log "image runs as root"; exit 1; }
buildah inspect --format '{{.Docker.Config.Healthcheck.Test}}' "$container" | grep -q "depthctl health" ||
  { log "no depthctl HEALTHCHECK"; exit 1; }

# Through the image's entrypoint, so its environment-to-flags mapping is tested too.
buildah run --isolation chroot --network host -e HOST=127.0.0.1 -e PORT="$port" \
  -e METRICS_PORT="$metrics_port" "$container" -- depth-entrypoint >"$work/server.log" 2>&1 &
server_pid=$!

depthctl=$BUILD_DIR/bin/depthctl
healthy=""
for _ in $(seq 120); do
  if "$depthctl" health --server="127.0.0.1:$port" --deadline_ms=1000 --retries=1 >/dev/null 2>&1; then
    healthy=1
    break
  fi
  kill -0 "$server_pid" 2>/dev/null || break
  sleep 0.5
done
[[ -n $healthy ]] || { log "server never became healthy"; cat "$work/server.log"; exit 1; }

"$depthctl" stereo --server="127.0.0.1:$port" --left="$ALOE/aloeL.jpg" --right="$ALOE/aloeR.jpg" \
  --out_dir="$work/out"
[[ -s $work/out/disparity.pfm ]] || { log "no disparity map"; exit 1; }

exec 3<>"/dev/tcp/127.0.0.1/$metrics_port"
printf 'GET /metrics HTTP/1.0\r\nHost: 127.0.0.1\r\n\r\n' >&3
grep -q '^depth_requests_total{.*rpc="EstimateStereo"' <&3 || { log "no EstimateStereo in /metrics"; exit 1; }
exec 3<&-

end=$(date +%s)
log "PASS build_s=$((build_done - start)) total_s=$((end - start))"
