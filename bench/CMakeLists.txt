# Benchmarks: each prints key=value lines.

# Native networks on synthetic inputs; links model/ only, so it also builds
# with -DDEPTH_BUILD_SERVICE=OFF against an official LibTorch.
add_executable(depth_model_bench depth_model_bench.cc)
target_link_libraries(depth_model_bench PRIVATE depth_model)
