# LibTorch-heavy: no sanitizer runs (see depth_add_gtest).
set(DEPTH_TEST_SANITIZE "")
# Tests for model/ outside the two networks.
depth_add_gtest(precision_test
  SOURCES precision_test.cc
  LIBS depth_precision)
