#include "server/service/warm_start.h"

#include <gtest/gtest.h>

#include <opencv2/core.hpp>

namespace depth::server {
namespace {

cv::Mat Gray(int level) { return cv::Mat(64, 96, CV_8UC3, cv::Scalar::all(level)); }

cv::Mat State(float value) { return cv::Mat(4, 6, CV_32F, cv::Scalar(value)); }

TEST(WarmStartTest, ThumbnailsAreEighthSizeGrayOfAnyDepth) {
  const cv::Mat rgb = WarmStart::Thumbnail(Gray(100));
  EXPECT_EQ(rgb.size(), cv::Size(12, 8));
  EXPECT_EQ(rgb.type(), CV_8UC1);
  EXPECT_EQ(rgb.at<uchar>(0, 0), 100);
  const cv::Mat gray16 = WarmStart::Thumbnail(cv::Mat(64, 96, CV_16UC1, cv::Scalar(100 * 257)));
  EXPECT_EQ(gray16.type(), CV_8UC1);
  EXPECT_EQ(gray16.at<uchar>(0, 0), 100);
}

TEST(WarmStartTest, TheNextFrameOfTheSameSceneStartsFromTheLastState) {
  WarmStart warm;
  const cv::Mat thumbnail = WarmStart::Thumbnail(Gray(100));
  EXPECT_TRUE(warm.StateFor(thumbnail, 1, false).empty()) << "nothing computed yet";
  warm.Remember(State(7), 1, thumbnail);
  // A small change (sensor noise, slow motion) keeps the state.
  const cv::Mat state = warm.StateFor(WarmStart::Thumbnail(Gray(105)), 1, false);
  ASSERT_FALSE(state.empty());
  EXPECT_EQ(state.at<float>(0, 0), 7);
}

TEST(WarmStartTest, ASceneCutAResetOrAnotherScaleStartsColdAndForgets) {
  const cv::Mat thumbnail = WarmStart::Thumbnail(Gray(100));
  {
    WarmStart warm;
    warm.Remember(State(7), 1, thumbnail);
    EXPECT_TRUE(warm.StateFor(WarmStart::Thumbnail(Gray(200)), 1, false).empty()) << "cut";
    EXPECT_TRUE(warm.StateFor(thumbnail, 1, false).empty()) << "forgotten";
  }
  {
    WarmStart warm;
    warm.Remember(State(7), 1, thumbnail);
    EXPECT_TRUE(warm.StateFor(thumbnail, 1, /*reset=*/true).empty());
    EXPECT_TRUE(warm.StateFor(thumbnail, 1, false).empty());
  }
  {
    WarmStart warm;
    warm.Remember(State(7), 1, thumbnail);
    EXPECT_TRUE(warm.StateFor(thumbnail, 2, false).empty()) << "another inference scale";
  }
  {
    WarmStart::Options strict;
    strict.scene_change_gray_levels = 2;
    WarmStart warm(strict);
    warm.Remember(State(7), 1, thumbnail);
    EXPECT_TRUE(warm.StateFor(WarmStart::Thumbnail(Gray(105)), 1, false).empty());
  }
}

}  // namespace
}  // namespace depth::server
