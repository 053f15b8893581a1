# The composition root. depth_server_app wires a server from options and an
# engine builder (no LibTorch: tests give it fakes); depth_engine_builder
# builds the configured engines (LibTorch); main.cc joins the two.
add_library(depth_server_app STATIC depth_server.cc engine_config.cc pair_sizes.cc)
target_link_libraries(depth_server_app PUBLIC
  depth_service depth_models depth_codec depth_scheduling depth_engine_api
  gRPC::grpc++ gRPC::grpc++_reflection absl::status absl::statusor absl::strings absl::time)
target_compile_definitions(depth_server_app PRIVATE DEPTH_SERVICE_VERSION="${PROJECT_VERSION}")

add_library(depth_engine_builder STATIC engine_builder.cc)
target_link_libraries(depth_engine_builder PUBLIC depth_server_app depth_engines)

add_executable(depth_server main.cc)
target_link_libraries(depth_server PRIVATE depth_engine_builder depth_model absl::flags
  absl::flags_parse absl::flags_usage)
