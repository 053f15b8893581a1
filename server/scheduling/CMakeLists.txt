# Batching worker pools, the two-stage pipeline, latency budgets and caches.
# No gRPC, no LibTorch.
add_library(depth_scheduling STATIC
  batch_queue.cc
  clock.cc
  executor.cc
  depth_pipeline.cc
  iteration_budget.cc
  memory_budget.cc
  memory_limit.cc
  memory_model.cc)
target_link_libraries(depth_scheduling PUBLIC depth_engine_seam opencv_core
  absl::status absl::statusor absl::strings absl::synchronization absl::time
  absl::flat_hash_map absl::hash Threads::Threads)
