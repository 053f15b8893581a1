# The compute seam (engine.h and the typed compute options, no LibTorch) and
# its implementations.
add_library(depth_compute_options STATIC compute_options.cc)
target_include_directories(depth_compute_options PUBLIC ${PROJECT_SOURCE_DIR})
target_link_libraries(depth_compute_options PUBLIC depth_precision_name absl::status absl::statusor
  absl::strings)

add_library(depth_engine_seam INTERFACE)
target_include_directories(depth_engine_seam INTERFACE ${PROJECT_SOURCE_DIR})
target_link_libraries(depth_engine_seam INTERFACE depth_compute_options opencv_core absl::status
  absl::statusor absl::time absl::span)

add_library(depth_engines STATIC
  sgbm_engine.cc
  stereoanywhere_engine.cc
  torch_mono_engine.cc
  torch_tensors.cc)
target_link_libraries(depth_engines PUBLIC depth_engine_seam depth_scheduling depth_model
  opencv_core opencv_imgproc opencv_calib3d absl::strings)
depth_use_torch_pch(depth_engines)
