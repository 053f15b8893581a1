# Whole CLI runs against real servers: ASan + UBSan (their threads are the
# servers', whose own tests run under TSan).
set(DEPTH_TEST_SANITIZE asan)
# depth_server and depthctl run as processes, checked against the fixtures.
depth_add_gtest(cli_end_to_end_test SOURCES cli_end_to_end_test.cc
  LIBS depth_client depth_checkpoint ${TORCH_LIBRARIES} ${OpenCV_LIBS} absl::strings absl::str_format
  TIMEOUT 900)
add_dependencies(cli_end_to_end_test depth_server depthctl)
# depthctl eval / calibrate / --calib against an SGBM depth_server process.
depth_add_gtest(cli_calibration_end_to_end_test SOURCES calibration_cli_test.cc
  LIBS depth_client opencv_calib3d absl::strings absl::str_format TIMEOUT 900)
add_dependencies(cli_calibration_end_to_end_test depth_server depthctl)
