# Tests for server/.
depth_add_gtest(server_unit_test
  SOURCES batch_queue_test.cc iteration_budget_test.cc resolution_cache_test.cc worker_pool_test.cc
          image_decoding_test.cc map_encoding_test.cc metrics_http_server_test.cc
          stereo_request_test.cc
  LIBS depth_server_core)
depth_add_gtest(sgbm_engine_test SOURCES sgbm_engine_test.cc LIBS depth_server_core)
depth_add_gtest(depth_service_test SOURCES depth_service_test.cc LIBS depth_server_core TIMEOUT 300)
depth_add_gtest(neural_service_test SOURCES neural_service_test.cc LIBS depth_server_core TIMEOUT 900)
depth_add_gtest(depth_server_process_test SOURCES depth_server_process_test.cc LIBS depth_server_core)
add_dependencies(depth_server_process_test depth_server)
depth_add_gtest(server_credentials_test SOURCES server_credentials_test.cc LIBS depth_server_core)
depth_add_gtest(stereoanywhere_engine_test SOURCES stereoanywhere_engine_test.cc LIBS depth_server_core TIMEOUT 900)
