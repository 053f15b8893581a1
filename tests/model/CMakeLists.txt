# Tests for model/: precision here, each part in its folder.
depth_add_gtest(precision_test
  SOURCES precision_test.cc
  LIBS depth_precision)

add_subdirectory(checkpoint)
add_subdirectory(stereoanywhere)
add_subdirectory(depth_anything_v2)
