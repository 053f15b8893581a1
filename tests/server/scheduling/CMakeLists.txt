# Scheduling alone: no gRPC, no LibTorch.
depth_add_gtest(scheduling_test
  SOURCES batch_queue_test.cc depth_pipeline_test.cc executor_test.cc idle_watch_test.cc largest_fit_test.cc
          memory_budget_test.cc process_limits_test.cc worker_pool_test.cc
  LIBS depth_scheduling opencv_imgproc)
