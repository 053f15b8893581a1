# Depth Anything v2 in LibTorch and TorchScript VFMs behind MonoDepthModel.
add_library(depth_vfm STATIC
  depth_anything_v2.cc
  dinov2.cc
  dinov2_layers.cc
  dpt_head.cc
  mono_model.cc
  opencv_cubic_resize.cc
  preprocess.cc
  row_products.cc
  softmax_rows.cc
)
target_link_libraries(depth_vfm PUBLIC ${TORCH_LIBRARIES} depth_checkpoint depth_precision depth_device_constants
  depth_parallel depth_cpu_kernels)
target_include_directories(depth_vfm PUBLIC ${PROJECT_SOURCE_DIR})
set_target_properties(depth_vfm PROPERTIES POSITION_INDEPENDENT_CODE ON)
depth_use_torch_pch(depth_vfm)
