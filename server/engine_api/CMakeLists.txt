# The compute seam: the engine interfaces (engine.h) and the typed compute
# options. No LibTorch.
add_library(depth_engine_api STATIC compute_options.cc)
target_include_directories(depth_engine_api PUBLIC ${PROJECT_SOURCE_DIR})
target_link_libraries(depth_engine_api PUBLIC depth_precision_name opencv_core absl::status
  absl::statusor absl::strings absl::time absl::span)
