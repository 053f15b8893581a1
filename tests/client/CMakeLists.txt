# Tests for client/, against the in-process FakeDepthService.
add_library(depth_client_fake STATIC fake_depth_service.cc)
target_include_directories(depth_client_fake PUBLIC ${PROJECT_SOURCE_DIR})
target_link_libraries(depth_client_fake PUBLIC depth_client gRPC::grpc++ depth_test_paths)

depth_add_gtest(client_map_io_test SOURCES map_io_test.cc LIBS depth_client)
depth_add_gtest(client_calibration_files_test SOURCES calibration_files_test.cc LIBS depth_client)
depth_add_gtest(client_geometry_files_test SOURCES geometry_files_test.cc LIBS depth_client)
depth_add_gtest(client_channel_test SOURCES channel_test.cc LIBS depth_client)
depth_add_gtest(client_messages_test SOURCES messages_test.cc LIBS depth_client)
depth_add_gtest(client_depth_client_test SOURCES depth_client_test.cc LIBS depth_client_fake)
depth_add_gtest(client_stream_resume_test SOURCES stream_resume_test.cc LIBS depth_client)
depth_add_gtest(client_stereo_stream_test SOURCES stereo_stream_test.cc LIBS depth_client_fake)
depth_add_gtest(client_depthctl_test SOURCES depthctl_test.cc LIBS depth_client_fake opencv_videoio)
add_dependencies(client_depthctl_test depthctl)

add_subdirectory(cli)

# The installed package works for a project outside the tree.
add_test(NAME client_install_test COMMAND ${CMAKE_COMMAND}
  -DBUILD_DIR=${CMAKE_BINARY_DIR} -DCONSUMER_DIR=${CMAKE_CURRENT_SOURCE_DIR}/install_consumer
  -DWORK_DIR=${CMAKE_CURRENT_BINARY_DIR}/install_test
  -P ${CMAKE_CURRENT_SOURCE_DIR}/install_test.cmake)
set_tests_properties(client_install_test PROPERTIES TIMEOUT 300)
