# Tests for model/stereoanywhere.
depth_add_gtest(stereo_anywhere_test
  SOURCES stereo_anywhere_test.cc
  LIBS depth_stereoanywhere)
depth_add_gtest(stereo_ops_test
  SOURCES correlation_test.cc extractor_test.cc guidance_test.cc hourglass_test.cc
          update_test.cc
  LIBS depth_stereoanywhere)
add_test(NAME depth_model_bench_parity
  COMMAND ${CMAKE_CURRENT_SOURCE_DIR}/model_bench_parity_test.sh
          $<TARGET_FILE:depth_model_bench> ${PROJECT_SOURCE_DIR})
set_tests_properties(depth_model_bench_parity PROPERTIES TIMEOUT 600 SKIP_RETURN_CODE 77)
