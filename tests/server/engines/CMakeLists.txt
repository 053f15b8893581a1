# The LibTorch engines take minutes uninstrumented: no sanitizer runs.
depth_add_gtest(engine_costs_test SOURCES iteration_budget_test.cc memory_model_test.cc
  LIBS depth_engine_costs)
depth_add_gtest(torch_tensors_test SOURCES torch_tensors_test.cc LIBS depth_engines SANITIZE)
depth_add_gtest(sgbm_engine_test SOURCES sgbm_engine_test.cc LIBS depth_sgbm_engine opencv_imgcodecs)
depth_add_gtest(stereoanywhere_engine_test SOURCES stereoanywhere_engine_test.cc LIBS depth_engines
  TIMEOUT 900 SANITIZE)
depth_add_gtest(torch_mono_engine_test SOURCES torch_mono_engine_test.cc LIBS depth_engines
  opencv_imgproc SANITIZE)
depth_add_gtest(device_memory_guard_test SOURCES device_memory_guard_test.cc
  LIBS depth_engines depth_scheduling SANITIZE)
