# Batching worker pools, the two-stage pipeline, memory admission and the
# executor. Reaches the engines through engine_api/ only. No gRPC, no LibTorch.
add_library(depth_scheduling STATIC
  batch_queue.cc
  depth_pipeline.cc
  executor.cc
  flow.cc
  idle_watch.cc
  largest_fit.cc
  memory_budget.cc
  process_limits.cc)
target_link_libraries(depth_scheduling PUBLIC depth_engine_api depth_server_base opencv_core
  opencv_imgproc absl::status absl::statusor absl::strings absl::synchronization absl::time
  absl::flat_hash_map absl::hash Threads::Threads)
