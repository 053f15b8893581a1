#include "client/cli/gt_metrics.h"

#include <cmath>
#include <limits>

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

TEST(DisparityErrorsTest, BadEpeAndKittiOutliersOverValidGroundTruth) {
  // Errors 0.5, 1.5, 2.5, 4 (4 > 5% of 100? no: 4 < 5), 4 (> 5% of 20 = 1),
  // a hole (error = gt = 10); unknown ground truth (0, inf, NaN) is skipped.
  const float inf = std::numeric_limits<float>::infinity();
  const cv::Mat gt = (cv::Mat_<float>(1, 9) << 10, 10, 10, 100, 20, 10, 0, inf, std::nanf(""));
  const cv::Mat d = (cv::Mat_<float>(1, 9) << 10.5f, 8.5f, 12.5f, 104, 24, 0, 5, 5, 5);
  absl::StatusOr<DisparityErrors> e = MeasureDisparityErrors(d, gt);
  ASSERT_TRUE(e.ok()) << e.status();
  EXPECT_EQ(e->gt_pixels, 6);
  EXPECT_EQ(e->estimated_pixels, 5);
  EXPECT_DOUBLE_EQ(e->Bad1(), 100.0 * 5 / 6);
  EXPECT_DOUBLE_EQ(e->Bad2(), 100.0 * 4 / 6);
  EXPECT_DOUBLE_EQ(e->Bad3(), 100.0 * 3 / 6);
  EXPECT_DOUBLE_EQ(e->D1(), 100.0 * 2 / 6);  // 24 vs 20 and the hole.
  EXPECT_DOUBLE_EQ(e->Epe(), (0.5 + 1.5 + 2.5 + 4 + 4 + 10) / 6);
  EXPECT_DOUBLE_EQ(e->Density(), 100.0 * 5 / 6);

  DisparityErrors pooled = *e;
  pooled.Add(*MeasureDisparityErrors(cv::Mat_<float>(1, 2, 3.f), cv::Mat_<float>(1, 2, 3.f)));
  EXPECT_EQ(pooled.gt_pixels, 8);
  EXPECT_DOUBLE_EQ(pooled.Bad3(), 100.0 * 3 / 8);
  EXPECT_DOUBLE_EQ(DisparityErrors().Epe(), 0);
  EXPECT_EQ(MeasureDisparityErrors(d, cv::Mat_<float>(2, 2)).status().code(),
            absl::StatusCode::kInvalidArgument);
}

TEST(MeanDisparityErrorsTest, AveragesPairByPairUnlikePooling) {
  // A small pair all wrong and a large one all right.
  const cv::Mat small_gt(1, 2, CV_32F, cv::Scalar(10)), small_d(1, 2, CV_32F, cv::Scalar(20));
  const cv::Mat large_gt(1, 8, CV_32F, cv::Scalar(10)), large_d = large_gt.clone();
  MeanDisparityErrors mean;
  DisparityErrors pooled;
  for (const auto& [d, gt] : {std::pair{small_d, small_gt}, std::pair{large_d, large_gt}}) {
    absl::StatusOr<DisparityErrors> e = MeasureDisparityErrors(d, gt);
    ASSERT_TRUE(e.ok());
    mean.Add(*e);
    pooled.Add(*e);
  }
  const MeanDisparityErrors m = mean.Mean();
  EXPECT_EQ(m.pairs, 2);
  EXPECT_DOUBLE_EQ(m.bad2, 50.0);
  EXPECT_DOUBLE_EQ(m.epe, 5.0);
  EXPECT_DOUBLE_EQ(pooled.Bad2(), 20.0);
  EXPECT_DOUBLE_EQ(pooled.Epe(), 2.0);
  EXPECT_EQ(MeanDisparityErrors().Mean().bad2, 0.0);
}

}  // namespace
}  // namespace depth::client::cli
