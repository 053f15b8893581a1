#include "client/cli/gt_metrics.h"

#include <gtest/gtest.h>
#include <opencv2/imgcodecs.hpp>

namespace depth::client::cli {
namespace {

TEST(BadPixelsTest, CountsHolesAsBadAndSplitsByConfidence) {
  const cv::Mat gt = (cv::Mat_<float>(1, 5) << 10, 10, 10, 10, 0);
  const cv::Mat disparity = (cv::Mat_<float>(1, 5) << 11, 13, 0, 10, 99);
  const cv::Mat confidence = (cv::Mat_<float>(1, 5) << 0.9f, 0.1f, 0.2f, 0.5f, 1.f);
  absl::StatusOr<BadPixelMetrics> m = BadPixels(disparity, confidence, gt);
  ASSERT_TRUE(m.ok());
  EXPECT_EQ(m->gt_pixels, 4);
  EXPECT_DOUBLE_EQ(m->bad_percent, 50.0);              // 13 (off by 3) and the hole.
  EXPECT_DOUBLE_EQ(m->confident_coverage_percent, 50.0);  // 0.9 and 0.5.
  EXPECT_DOUBLE_EQ(m->confident_bad_percent, 0.0);

  absl::StatusOr<BadPixelMetrics> no_confidence = BadPixels(disparity, cv::Mat(), gt);
  ASSERT_TRUE(no_confidence.ok());
  EXPECT_DOUBLE_EQ(no_confidence->confident_bad_percent, 50.0);
  EXPECT_EQ(BadPixels(disparity, confidence, cv::Mat(2, 2, CV_32FC1)).status().code(),
            absl::StatusCode::kInvalidArgument);
}

TEST(ReadGroundTruthTest, DividesByTheScale) {
  const std::string path = ::testing::TempDir() + "/gt.png";
  const cv::Mat stored = (cv::Mat_<uint8_t>(1, 2) << 0, 90);
  ASSERT_TRUE(cv::imwrite(path, stored));
  absl::StatusOr<cv::Mat> gt = ReadGroundTruth(path, 3.0);
  ASSERT_TRUE(gt.ok()) << gt.status();
  EXPECT_EQ(gt->at<float>(0, 0), 0.f);
  EXPECT_EQ(gt->at<float>(0, 1), 30.f);
  EXPECT_EQ(ReadGroundTruth("/no/gt.png", 1).status().code(), absl::StatusCode::kNotFound);
}

}  // namespace
}  // namespace depth::client::cli
