# Scheduling alone: no gRPC, no LibTorch.
depth_add_gtest(scheduling_test
  SOURCES batch_queue_test.cc depth_pipeline_test.cc iteration_budget_test.cc lru_cache_test.cc
          memory_budget_test.cc memory_limit_test.cc memory_model_test.cc
          worker_pool_test.cc
  LIBS depth_scheduling opencv_imgproc)
