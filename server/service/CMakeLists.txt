# The gRPC edge: the service, its calls and streams, credentials, metrics and
# their endpoint. No LibTorch: the engines come in through the pipeline.
add_library(depth_service STATIC
  callers.cc
  calls.cc
  depth_service.cc
  inflight_limiter.cc
  health_service.cc
  metrics_http_server.cc
  open_call_limit.cc
  server_credentials.cc
  server_metrics.cc
  stream_session.cc
  tenants.cc
  warm_start.cc)
target_link_libraries(depth_service PUBLIC
  depth_models depth_codec depth_scheduling depth_engine_api depth_proto
  gRPC::grpc++ prometheus-cpp::core OpenSSL::Crypto
  absl::status absl::statusor absl::strings absl::synchronization absl::time
  absl::flat_hash_map Threads::Threads)
