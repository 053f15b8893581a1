# The API's wire formats (maps, images, depth from disparity, rectification
# tables): one codec for the server and the client. Links the generated messages and OpenCV only.
add_library(depth_wire STATIC depth_from_disparity.cc image_codec.cc map_codec.cc rectify_map.cc)
add_library(depth::wire ALIAS depth_wire)
target_include_directories(depth_wire PUBLIC
  $<BUILD_INTERFACE:${PROJECT_SOURCE_DIR}> $<INSTALL_INTERFACE:${CMAKE_INSTALL_INCLUDEDIR}>)
target_link_libraries(depth_wire PUBLIC depth_proto_messages opencv_core opencv_imgproc
  opencv_imgcodecs opencv_calib3d absl::status absl::statusor absl::strings)
set_target_properties(depth_wire PROPERTIES POSITION_INDEPENDENT_CODE ON EXPORT_NAME wire)
