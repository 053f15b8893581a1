# Native networks and checkpoint reading. Links LibTorch alone (no gRPC, no
# OpenCV), so it also builds against an official LibTorch 2.x distribution.
# Compute precisions and their names, without LibTorch (precision_name.h): the
# server's configuration uses them too.
add_library(depth_precision_name STATIC precision_name.cc)
target_include_directories(depth_precision_name PUBLIC ${PROJECT_SOURCE_DIR})
set_target_properties(depth_precision_name PROPERTIES POSITION_INDEPENDENT_CODE ON)

# Compute precision and autocast (precision.h), shared by both networks.
add_library(depth_precision STATIC precision.cc)
target_link_libraries(depth_precision PUBLIC depth_precision_name ${TORCH_LIBRARIES})
target_include_directories(depth_precision PUBLIC ${PROJECT_SOURCE_DIR})
set_target_properties(depth_precision PROPERTIES POSITION_INDEPENDENT_CODE ON)

# Shape-dependent constants kept per device (device_constants.h), shared by
# both networks.
add_library(depth_device_constants STATIC device_constants.cc)
target_link_libraries(depth_device_constants PUBLIC ${TORCH_LIBRARIES})
target_include_directories(depth_device_constants PUBLIC ${PROJECT_SOURCE_DIR})
set_target_properties(depth_device_constants PROPERTIES POSITION_INDEPENDENT_CODE ON)

# Loops split over LibTorch's intra-op threads (parallel_chunks.h). Built with
# OpenMP, and without the precompiled LibTorch header, which is not.
find_package(OpenMP REQUIRED COMPONENTS CXX)
add_library(depth_parallel STATIC parallel_chunks.cc)
target_link_libraries(depth_parallel PUBLIC ${TORCH_LIBRARIES} PRIVATE OpenMP::OpenMP_CXX)
target_include_directories(depth_parallel PUBLIC ${PROJECT_SOURCE_DIR})
set_target_properties(depth_parallel PROPERTIES POSITION_INDEPENDENT_CODE ON)

add_subdirectory(checkpoint)
add_subdirectory(stereoanywhere)
add_subdirectory(depth_anything_v2)

# Process-wide allocator setting for large CPU tensors (host_memory.h).
add_library(depth_host_memory STATIC host_memory.cc)
target_include_directories(depth_host_memory PUBLIC ${PROJECT_SOURCE_DIR})

# Process-wide choice of ATen's CPU kernels (cpu_kernels.h).
add_library(depth_cpu_kernels STATIC cpu_kernels.cc)
target_include_directories(depth_cpu_kernels PUBLIC ${PROJECT_SOURCE_DIR})

add_library(depth_model INTERFACE)
target_link_libraries(depth_model INTERFACE depth_checkpoint depth_stereoanywhere depth_vfm
  depth_host_memory depth_cpu_kernels)
