#include "proto/wire/depth_from_disparity.h"

#include <gtest/gtest.h>
#include <opencv2/core.hpp>

namespace depth::wire {
namespace {

TEST(DepthFromDisparityTest, DividesFocalBaselineAndZeroesHoles) {
  const cv::Mat disparity = (cv::Mat_<float>(1, 4) << 10.f, 0.f, -2.f, 40.f);
  const cv::Mat depth = DepthFromDisparity(disparity, 80.0);
  EXPECT_FLOAT_EQ(depth.at<float>(0, 0), 8.f);
  EXPECT_EQ(depth.at<float>(0, 1), 0.f);
  EXPECT_EQ(depth.at<float>(0, 2), 0.f);
  EXPECT_FLOAT_EQ(depth.at<float>(0, 3), 2.f);
}

TEST(DepthFromDisparityServerTest, DividesAndZeroesHoles) {
  const cv::Mat disparity = (cv::Mat_<float>(1, 3) << 2.0f, 0.0f, -1.0f);
  const cv::Mat depth = DepthFromDisparity(disparity, 10.0);
  EXPECT_FLOAT_EQ(depth.at<float>(0, 0), 5.0f);
  EXPECT_EQ(depth.at<float>(0, 1), 0.0f);
  EXPECT_EQ(depth.at<float>(0, 2), 0.0f);
}

}  // namespace
}  // namespace depth::wire
