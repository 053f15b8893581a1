# The model repository: model.pbtxt configurations, version fingerprints,
# and the versions serving by name with their leases and reloads. Builds on
# scheduling/ (a version owns a pipeline) and codec/ (its request limits);
# the service resolves requests here. No gRPC, no LibTorch.
add_library(depth_models STATIC fingerprint.cc model_config.cc model_repository.cc)
target_link_libraries(depth_models PUBLIC depth_codec depth_scheduling depth_server_base
  depth_proto_messages OpenSSL::Crypto absl::status absl::statusor absl::strings
  absl::synchronization absl::time Threads::Threads)
