# Requests in, jobs out, responses back: validation and planning, image
# decoding, response filling. Proto messages only (no gRPC, no LibTorch).
add_library(depth_codec STATIC
  image_decoding.cc
  stereo_request.cc)
target_link_libraries(depth_codec PUBLIC depth_scheduling depth_wire depth_proto_messages
  opencv_core opencv_imgproc opencv_imgcodecs absl::status absl::statusor absl::strings)
