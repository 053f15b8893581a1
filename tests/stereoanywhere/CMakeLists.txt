# Tests for model/stereoanywhere.
depth_add_gtest(stereo_anywhere_test
  SOURCES stereo_anywhere_test.cc
  LIBS depth_stereoanywhere)
depth_add_gtest(stereo_ops_test
  SOURCES correlation_test.cc guidance_test.cc
  LIBS depth_stereoanywhere)
