# Each engine's own cost knowledge, LibTorch-free so that its tests stay
# light: peak-memory formulas and the iteration budget.
add_library(depth_engine_costs STATIC iteration_budget.cc memory_model.cc)
target_link_libraries(depth_engine_costs PUBLIC depth_server_base absl::synchronization
  absl::time)

# The embedded classical engine: OpenCV alone, no LibTorch.
add_library(depth_sgbm_engine STATIC sgbm_engine.cc)
target_link_libraries(depth_sgbm_engine PUBLIC depth_engine_api depth_engine_costs
  depth_server_base opencv_core opencv_imgproc opencv_calib3d absl::strings)

# Every engine: the neural ones on LibTorch, and SGBM.
add_library(depth_engines STATIC
  device_memory.cc
  device_memory_guard.cc
  stereoanywhere_engine.cc
  torch_mono_engine.cc
  torch_tensors.cc)
target_link_libraries(depth_engines PUBLIC depth_sgbm_engine depth_engine_api depth_engine_costs
  depth_server_base depth_model opencv_core opencv_imgproc absl::strings)
depth_use_torch_pch(depth_engines)
# A CUDA LibTorch: device memory is read from and handed back to the caching
# allocator.
if(TORCH_CUDA_LIBRARIES)
  target_compile_definitions(depth_engines PRIVATE DEPTH_WITH_CUDA=1)
endif()
