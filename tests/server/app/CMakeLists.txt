# The composition root: flags' types, the real engines behind the service,
# and depth_server processes.
depth_add_gtest(engine_config_test SOURCES engine_config_test.cc pair_sizes_test.cc
  LIBS depth_server_app absl::flags_marshalling)
depth_add_gtest(neural_service_test SOURCES neural_service_test.cc LIBS depth_engine_builder
  TIMEOUT 900 SANITIZE)
depth_add_gtest(depth_server_process_test SOURCES depth_server_process_test.cc
  LIBS depth_service)
add_dependencies(depth_server_process_test depth_server)
# It measures the server's resident memory and how fast a refusal comes,
# both of which the sanitizers inflate: no sanitizer runs.
depth_add_gtest(memory_admission_process_test SOURCES memory_admission_process_test.cc
  LIBS depth_service TIMEOUT 600 SANITIZE)
add_dependencies(memory_admission_process_test depth_server)
# Loads Stereo Anywhere three times and computes it under 4 callers.
depth_add_gtest(model_repository_process_test SOURCES model_repository_process_test.cc
  LIBS depth_proto depth_checkpoint_writer depth_checkpoint opencv_core TIMEOUT 900)
add_dependencies(model_repository_process_test depth_server)
# The automatic budget on a device, with fake engines reporting one.
depth_add_gtest(device_memory_budget_test SOURCES device_memory_budget_test.cc
  LIBS depth_server_app)
