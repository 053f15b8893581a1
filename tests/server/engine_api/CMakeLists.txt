depth_add_gtest(compute_options_test SOURCES compute_options_test.cc
  LIBS depth_engine_api absl::flags_marshalling)
