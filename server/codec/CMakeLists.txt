# Requests in, jobs out, responses back: validation and planning, image
# decoding, calibration and rectification, metric maps, response filling.
# Proto messages only (no gRPC, no LibTorch).
add_library(depth_codec STATIC
  calibration.cc
  disparity_geometry.cc
  image_decoding.cc
  mono_request.cc
  rectifier.cc
  responses.cc
  stereo_request.cc)
target_link_libraries(depth_codec PUBLIC depth_scheduling depth_wire depth_proto_messages
  opencv_core opencv_imgproc opencv_imgcodecs opencv_calib3d absl::status absl::statusor
  absl::strings absl::synchronization absl::time)
