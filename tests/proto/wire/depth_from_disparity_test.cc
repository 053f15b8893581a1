#include "proto/wire/depth_from_disparity.h"

#include <gtest/gtest.h>

#include <cmath>

#include <opencv2/core.hpp>

namespace depth::wire {
namespace {

DisparityGeometry FocalBaseline(double focal_baseline) {
  DisparityGeometry g;
  g.focal_baseline = focal_baseline;
  return g;
}

// Holes (disparity <= 0) are NaN: metric outputs mark invalid pixels so.
TEST(DepthFromDisparityTest, DividesFocalBaselineAndMarksHolesNaN) {
  const cv::Mat disparity = (cv::Mat_<float>(1, 4) << 10.f, 0.f, -2.f, 40.f);
  const cv::Mat depth = DepthMap(disparity, FocalBaseline(80.0));
  EXPECT_FLOAT_EQ(depth.at<float>(0, 0), 8.f);
  EXPECT_TRUE(std::isnan(depth.at<float>(0, 1)));
  EXPECT_TRUE(std::isnan(depth.at<float>(0, 2)));
  EXPECT_FLOAT_EQ(depth.at<float>(0, 3), 2.f);
}

TEST(DepthFromDisparityTest, NonFiniteDisparityIsAHole) {
  const cv::Mat disparity = (cv::Mat_<float>(1, 3) << 2.0f, NAN, INFINITY);
  const cv::Mat depth = DepthMap(disparity, FocalBaseline(10.0));
  EXPECT_FLOAT_EQ(depth.at<float>(0, 0), 5.0f);
  EXPECT_TRUE(std::isnan(depth.at<float>(0, 1)));
  EXPECT_TRUE(std::isnan(depth.at<float>(0, 2)));
}

}  // namespace
}  // namespace depth::wire
