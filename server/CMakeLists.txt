# The service: request decoding, engines, batching pools, metrics, gRPC edge.
add_library(depth_server_core STATIC
  batch_queue.cc
  depth_pipeline.cc
  depth_server.cc
  depth_service.cc
  image_decoding.cc
  iteration_budget.cc
  map_encoding.cc
  metrics_http_server.cc
  server_credentials.cc
  server_metrics.cc
  sgbm_engine.cc
  stereo_request.cc
  stereoanywhere_engine.cc
  torch_mono_engine.cc
  torch_tensors.cc
)
target_include_directories(depth_server_core PUBLIC ${PROJECT_SOURCE_DIR})
target_link_libraries(depth_server_core PUBLIC
  depth_proto
  depth_model
  gRPC::grpc++ gRPC::grpc++_reflection
  ${OpenCV_LIBS}
  prometheus-cpp::core
  absl::status absl::statusor absl::strings absl::synchronization absl::time
  absl::flat_hash_map absl::span
  Threads::Threads)

add_executable(depth_server main.cc)
target_link_libraries(depth_server PRIVATE depth_server_core absl::flags absl::flags_parse absl::flags_usage)
