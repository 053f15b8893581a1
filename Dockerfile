# Depth service image: depth_server and depthctl on Debian 12.
#
#   docker build -t depth-server .                      # compiles from source
#   docker build --target prebuilt -t depth-server .    # reuses build/bin/* from the host
#   docker run -p 50051:50051 -p 9464:9464 -v $PWD/weights:/models:ro \
#     -e STEREO_WEIGHTS=/models/sceneflow.pth -e VFM_WEIGHTS=/models/depth_anything_v2_vitl.pth depth-server
#
# GPU hosts (CUDA variant, see deploy/README.md): an official CUDA LibTorch
# replaces Debian's CPU one, compiled against Debian's CUDA toolkit:
#   docker build --build-arg LIBTORCH_URL=https://download.pytorch.org/libtorch/cu118/libtorch-cxx11-abi-shared-with-deps-2.1.2%2Bcu118.zip \
#     -t depth-server:cuda .
#   docker run --gpus all -e DEVICE=cuda ... depth-server:cuda
#
# Every package name comes from scripts/packages.txt (tags build, runtime, cuda),
# except the CUDA variant's toolkit: it is in non-free, which setup.sh does not use.
ARG BASE_IMAGE=debian:bookworm

FROM ${BASE_IMAGE} AS base
COPY scripts/packages.txt /usr/local/share/depth/packages.txt
COPY deploy/docker/install-packages.sh /usr/local/bin/install-packages

# Only what runs: the shared libraries of the two binaries.
FROM base AS runtime-base
ARG LIBTORCH_URL=""
RUN SKIP_PACKAGES="${LIBTORCH_URL:+^libtorch}" install-packages runtime
RUN groupadd --system --gid 10001 depth \
 && useradd --system --uid 10001 --gid depth --no-create-home --home-dir /nonexistent \
      --shell /usr/sbin/nologin depth \
 && mkdir -p /models
COPY deploy/docker/entrypoint.sh /usr/local/bin/depth-entrypoint
ENV PORT=50051 METRICS_PORT=9464 DEVICE=cpu STEREO_WEIGHTS="" VFM_WEIGHTS="" VFM_TORCHSCRIPT=""
# The NVIDIA container runtime mounts the GPUs and the driver's compute
# libraries only when asked; harmless on CPU nodes.
ENV NVIDIA_VISIBLE_DEVICES=all NVIDIA_DRIVER_CAPABILITIES=compute,utility
VOLUME /models
EXPOSE 50051 9464
USER depth
HEALTHCHECK --interval=15s --timeout=5s --start-period=120s --retries=3 \
  CMD depthctl health --server=127.0.0.1:${PORT} --deadline_ms=3000 --retries=1 || exit 1
ENTRYPOINT ["depth-entrypoint"]

# The host's binaries (scripts/container_test.sh): they were built on the same
# Debian release against the same packages.
FROM runtime-base AS prebuilt
ARG PREBUILT_BIN=build/bin
COPY ${PREBUILT_BIN}/depth_server ${PREBUILT_BIN}/depthctl /usr/local/bin/

FROM base AS build
ARG LIBTORCH_URL=""
# The official CUDA LibTorch's CMake config needs a CUDA toolkit (Debian's is
# 11.8, in non-free: pair it with a cu118 LibTorch).
ARG CUDA_TOOLKIT=nvidia-cuda-toolkit
RUN if [ -n "$LIBTORCH_URL" ]; then \
      sed -i -e 's/^\(deb .* bookworm\) main$/\1 main contrib non-free/' /etc/apt/sources.list 2>/dev/null; \
      sed -i -e 's/^Components: main$/Components: main contrib non-free/' /etc/apt/sources.list.d/debian.sources 2>/dev/null; \
      true \
      && SKIP_PACKAGES='^libtorch' install-packages build cuda \
      && apt-get update -qq && apt-get install -y -q --no-install-recommends "$CUDA_TOOLKIT" \
      && rm -rf /var/lib/apt/lists/* \
      && curl -fsSL -o /tmp/libtorch.zip "$LIBTORCH_URL" \
      && unzip -q /tmp/libtorch.zip -d /opt && rm /tmp/libtorch.zip; \
    else \
      install-packages build; \
    fi \
 && mkdir -p /opt/libtorch/lib
WORKDIR /src
COPY CMakeLists.txt ./
COPY proto proto
COPY model model
COPY server server
COPY client client
COPY bench bench
RUN cmake -S . -B /build -DCMAKE_BUILD_TYPE=Release -DDEPTH_BUILD_TESTS=OFF \
      ${LIBTORCH_URL:+-DCMAKE_PREFIX_PATH=/opt/libtorch} \
 && cmake --build /build --target depth_server depthctl -j"$(nproc)"

# Default target: compiled from source.
FROM runtime-base AS runtime
# Empty for Debian's LibTorch; the CUDA distribution's libraries (CUDA runtime,
# cuDNN and cuBLAS included) otherwise, found through the binaries' RUNPATH.
COPY --from=build /opt/libtorch/lib /opt/libtorch/lib
COPY --from=build /build/bin/depth_server /build/bin/depthctl /usr/local/bin/
