# Tests for model/checkpoint.
depth_add_gtest(depth_checkpoint_test
  SOURCES
    json_test.cc
    safetensors_test.cc
  LIBS depth_checkpoint)
