# depth_server and depthctl run as processes, checked against the fixtures.
depth_add_gtest(cli_end_to_end_test SOURCES cli_end_to_end_test.cc
  LIBS depth_client depth_checkpoint ${TORCH_LIBRARIES} ${OpenCV_LIBS} absl::strings absl::str_format
  TIMEOUT 900)
add_dependencies(cli_end_to_end_test depth_server depthctl)
