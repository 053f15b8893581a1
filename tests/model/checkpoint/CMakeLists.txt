# Hostile input, no threads: ASan + UBSan only.
set(DEPTH_TEST_SANITIZE asan)
# Tests for model/checkpoint.
depth_add_gtest(depth_checkpoint_test
  SOURCES
    corruption_test.cc
    crc32_test.cc
    json_test.cc
    safetensors_test.cc
    state_dict_test.cc
    torch_checkpoint_test.cc
    unpickler_test.cc
    zip_archive_test.cc
  LIBS depth_checkpoint depth_checkpoint_writer)
