# The gRPC edge with fake engines: none of these links LibTorch.
depth_add_gtest(service_unit_test
  SOURCES callers_test.cc calls_test.cc inflight_limiter_test.cc metrics_http_server_test.cc
          server_metrics_test.cc stream_session_test.cc tenants_test.cc warm_start_test.cc
  LIBS depth_service)
depth_add_gtest(depth_service_test SOURCES depth_service_test.cc
  LIBS depth_server_app depth_sgbm_engine TIMEOUT 300)
depth_add_gtest(server_credentials_test SOURCES server_credentials_test.cc
  LIBS depth_server_app depth_sgbm_engine)
# Its test bodies run OpenCV's TBB and OpenBLAS's OpenMP thread pools beside
# the server's, whose uninstrumented synchronisation TSan misjudges (stack
# mutexes of OpenCV's parallel loops, libgomp's barriers): ASan only. The
# server's threads are depth_service_test's under TSan.
depth_add_gtest(geometry_service_test SOURCES geometry_service_test.cc
  LIBS depth_server_app depth_sgbm_engine TIMEOUT 300 SANITIZE asan)
