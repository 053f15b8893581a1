# Stereo Anywhere network (LibTorch only).
add_library(depth_stereoanywhere
  correlation.cc
  extractor.cc
  guidance.cc
  hourglass.cc
  stereo_anywhere.cc
  update.cc)
target_link_libraries(depth_stereoanywhere PUBLIC depth_checkpoint depth_precision depth_device_constants depth_parallel
  ${TORCH_LIBRARIES})
target_include_directories(depth_stereoanywhere PUBLIC ${PROJECT_SOURCE_DIR})
# CorrelationPyramid::LookupOnCpu rounds each step as the tensor operations
# do: no fused multiply-adds, whatever the target architecture.
set_source_files_properties(correlation.cc PROPERTIES COMPILE_OPTIONS -ffp-contract=off)
depth_use_torch_pch(depth_stereoanywhere)
