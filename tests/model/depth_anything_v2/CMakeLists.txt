# Tests for model/depth_anything_v2.
depth_add_gtest(vfm_preprocess_test SOURCES preprocess_test.cc LIBS depth_vfm)
depth_add_gtest(vfm_dinov2_layers_test SOURCES dinov2_layers_test.cc LIBS depth_vfm)
depth_add_gtest(vfm_softmax_rows_test SOURCES softmax_rows_test.cc LIBS depth_vfm)
depth_add_gtest(vfm_dinov2_test SOURCES dinov2_test.cc LIBS depth_vfm)
depth_add_gtest(vfm_depth_anything_v2_test SOURCES depth_anything_v2_test.cc LIBS depth_vfm)
depth_add_gtest(vfm_mono_model_test SOURCES mono_model_test.cc LIBS depth_vfm)
# Links OpenCV (the tests may; model/ does not) to compare with cv::resize.
depth_add_gtest(vfm_opencv_cubic_resize_test SOURCES opencv_cubic_resize_test.cc
  LIBS depth_vfm opencv_core opencv_imgproc)
