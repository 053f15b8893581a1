# Hardening: malformed-input corpus and fault injection against in-process servers.
depth_add_gtest(bad_input_test SOURCES bad_input_test.cc LIBS depth_server_app depth_sgbm_engine TIMEOUT 300)
depth_add_gtest(fault_test SOURCES fault_test.cc LIBS depth_server_app depth_sgbm_engine TIMEOUT 300)
add_dependencies(fault_test depth_server depthctl)
add_executable(crop_image crop_image.cc)
target_link_libraries(crop_image PRIVATE ${OpenCV_LIBS})
depth_add_gtest(hostile_client_test SOURCES hostile_client_test.cc
  LIBS depth_server_app depth_sgbm_engine TIMEOUT 300)
add_dependencies(hostile_client_test depth_server)
# Streams and calls losing one of two depth_server replicas (killed, drained).
depth_add_gtest(stream_failover_test SOURCES stream_failover_test.cc
  LIBS depth_client opencv_imgcodecs absl::strings absl::str_format TIMEOUT 600 SANITIZE asan)
add_dependencies(stream_failover_test depth_server depthctl)
