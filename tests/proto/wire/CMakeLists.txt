# The wire codec that server and client share.
depth_add_gtest(wire_test SOURCES wire_codec_test.cc map_codec_test.cc depth_from_disparity_test.cc
  LIBS depth_wire)
