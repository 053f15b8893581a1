depth_add_gtest(codec_test
  SOURCES calibration_test.cc image_decoding_test.cc memory_options_test.cc responses_test.cc
          mono_request_test.cc stereo_request_test.cc
  LIBS depth_codec)
