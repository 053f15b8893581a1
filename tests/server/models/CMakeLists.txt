# The model repository alone: configurations, fingerprints, versions and
# swaps over fake engines. No gRPC, no LibTorch.
depth_add_gtest(models_test
  SOURCES fingerprint_test.cc model_config_test.cc model_repository_test.cc
  LIBS depth_models opencv_imgproc)
