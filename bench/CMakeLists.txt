# Benchmarks: each prints key=value lines.

# Native networks on synthetic inputs; links model/ only, so it also builds
# with -DDEPTH_BUILD_SERVICE=OFF against an official LibTorch.
add_executable(depth_model_bench depth_model_bench.cc)
target_link_libraries(depth_model_bench PRIVATE depth_model depth_checkpoint_writer)

if(DEPTH_BUILD_SERVICE)
  # Serving overhead, stream pipelining and latency budgets over loopback gRPC.
  add_executable(depth_serving_bench serving_bench.cc)
  target_link_libraries(depth_serving_bench PRIVATE depth_engine_builder absl::flags absl::flags_parse)

  # Rectification per frame: building remap tables (cache miss) vs remapping.
  add_executable(depth_rectification_bench rectification_bench.cc)
  target_link_libraries(depth_rectification_bench PRIVATE depth_codec)

  # Peak RSS of the real networks beside the scheduling layer's memory model.
  add_executable(depth_memory_bench memory_bench.cc)
  target_link_libraries(depth_memory_bench PRIVATE depth_engines depth_model)
endif()
