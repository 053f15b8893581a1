# Generic helpers every room may use: the clock, the LRU cache and its key.
add_library(depth_server_base STATIC clock.cc)
target_include_directories(depth_server_base PUBLIC ${PROJECT_SOURCE_DIR})
target_link_libraries(depth_server_base PUBLIC absl::synchronization absl::time
  absl::flat_hash_map absl::hash)
