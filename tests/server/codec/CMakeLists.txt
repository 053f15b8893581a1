depth_add_gtest(codec_test
  SOURCES image_decoding_test.cc memory_options_test.cc stereo_request_test.cc LIBS depth_codec)
