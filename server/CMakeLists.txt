# The service: request decoding, engines, batching pools, metrics, gRPC edge.
add_library(depth_server_core STATIC
  image_decoding.cc
  map_encoding.cc
  sgbm_engine.cc
)
target_include_directories(depth_server_core PUBLIC ${PROJECT_SOURCE_DIR})
target_link_libraries(depth_server_core PUBLIC
  depth_proto
  ${OpenCV_LIBS}
  absl::status absl::statusor absl::strings absl::synchronization absl::time
  absl::flat_hash_map absl::span
  Threads::Threads)
