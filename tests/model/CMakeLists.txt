# Tests for model/: precision here, each part in its folder. LibTorch-heavy:
# no sanitizer runs (see depth_add_gtest), but for checkpoint/'s own.
set(DEPTH_TEST_SANITIZE "")
depth_add_gtest(precision_test
  SOURCES precision_test.cc
  LIBS depth_precision)

add_subdirectory(checkpoint)
add_subdirectory(stereoanywhere)
add_subdirectory(depth_anything_v2)
# Environment only: no LibTorch.
depth_add_gtest(cpu_kernels_test SOURCES cpu_kernels_test.cc LIBS depth_cpu_kernels)
# Its own process: it fills the process-wide store to its bound.
depth_add_gtest(device_constants_test SOURCES device_constants_test.cc LIBS depth_vfm)
depth_add_gtest(parallel_chunks_test SOURCES parallel_chunks_test.cc LIBS depth_parallel)
