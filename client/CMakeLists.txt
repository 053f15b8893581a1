# client/: the C++ client library (depth::client) and the depthctl CLI.
add_library(depth_client STATIC
  calibration_files.cc
  channel.cc
  depth_client.cc
  file_bytes.cc
  grpc_status.cc
  left_view_colors.cc
  map_io.cc
  messages.cc
  point_cloud_io.cc
  stereo_stream.cc
  stream_resume.cc)
add_library(depth::client ALIAS depth_client)
target_include_directories(depth_client PUBLIC
  $<BUILD_INTERFACE:${PROJECT_SOURCE_DIR}>
  $<INSTALL_INTERFACE:${CMAKE_INSTALL_INCLUDEDIR}>)
target_link_libraries(depth_client PUBLIC
  depth_proto depth_wire gRPC::grpc++ absl::status absl::statusor absl::strings absl::time
  absl::random_random
  opencv_core opencv_imgproc opencv_imgcodecs opencv_calib3d)
set_target_properties(depth_client PROPERTIES EXPORT_NAME client)

add_library(depthctl_commands STATIC
  cli/bench_command.cc
  cli/calibrate_command.cc
  cli/eval_command.cc
  cli/eval_dataset.cc
  cli/frame_source.cc
  cli/gt_metrics.cc
  cli/mono_command.cc
  cli/progress.cc
  cli/server_commands.cc
  cli/stereo_command.cc
  cli/stereo_outputs.cc
  cli/stream_command.cc)
target_link_libraries(depthctl_commands PUBLIC depth_client opencv_videoio absl::str_format)

add_executable(depthctl depthctl_main.cc)
target_link_libraries(depthctl PRIVATE depthctl_commands absl::flags absl::flags_parse
  absl::flags_reflection absl::flags_usage)

# Installation: the library, its headers and the generated API headers, and a
# package config so that `find_package(DepthClient CONFIG)` gives depth::client.
include(GNUInstallDirs)
include(CMakePackageConfigHelpers)
set(DEPTH_CLIENT_CMAKE_DIR ${CMAKE_INSTALL_LIBDIR}/cmake/DepthClient)
install(TARGETS depth_client depth_wire depth_proto depth_proto_messages EXPORT DepthClientTargets
  ARCHIVE DESTINATION ${CMAKE_INSTALL_LIBDIR} COMPONENT depth_client)
install(TARGETS depthctl RUNTIME DESTINATION ${CMAKE_INSTALL_BINDIR} COMPONENT depth_client)
install(FILES calibration_files.h channel.h client_options.h depth_client.h file_bytes.h
  grpc_status.h left_view_colors.h map_io.h messages.h point_cloud_io.h stereo_stream.h
  stream_resume.h
  DESTINATION ${CMAKE_INSTALL_INCLUDEDIR}/client COMPONENT depth_client)
install(DIRECTORY ${PROJECT_SOURCE_DIR}/proto/wire/ DESTINATION ${CMAKE_INSTALL_INCLUDEDIR}/proto/wire
  COMPONENT depth_client FILES_MATCHING PATTERN "*.h")
install(DIRECTORY ${DEPTH_PROTO_GEN_DIR}/ DESTINATION ${CMAKE_INSTALL_INCLUDEDIR}
  COMPONENT depth_client FILES_MATCHING PATTERN "*.h")
install(EXPORT DepthClientTargets NAMESPACE depth:: DESTINATION ${DEPTH_CLIENT_CMAKE_DIR}
  COMPONENT depth_client)
configure_package_config_file(cmake/DepthClientConfig.cmake.in
  ${CMAKE_CURRENT_BINARY_DIR}/DepthClientConfig.cmake
  INSTALL_DESTINATION ${DEPTH_CLIENT_CMAKE_DIR})
write_basic_package_version_file(${CMAKE_CURRENT_BINARY_DIR}/DepthClientConfigVersion.cmake
  COMPATIBILITY SameMinorVersion)
install(FILES ${CMAKE_CURRENT_BINARY_DIR}/DepthClientConfig.cmake
  ${CMAKE_CURRENT_BINARY_DIR}/DepthClientConfigVersion.cmake
  DESTINATION ${DEPTH_CLIENT_CMAKE_DIR} COMPONENT depth_client)
