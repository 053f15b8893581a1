# The gRPC edge: service, server, credentials, metrics and their endpoint.
add_library(depth_service STATIC
  depth_server.cc
  depth_service.cc
  metrics_http_server.cc
  server_credentials.cc
  server_metrics.cc
  stream_session.cc)
target_link_libraries(depth_service PUBLIC
  depth_codec depth_scheduling depth_engines depth_proto
  gRPC::grpc++ gRPC::grpc++_reflection prometheus-cpp::core
  absl::status absl::statusor absl::strings absl::synchronization absl::time
  absl::flat_hash_set Threads::Threads)

target_compile_definitions(depth_service PRIVATE DEPTH_SERVICE_VERSION="${PROJECT_VERSION}")

add_executable(depth_server main.cc)
target_link_libraries(depth_server PRIVATE depth_service absl::flags absl::flags_parse absl::flags_usage)
