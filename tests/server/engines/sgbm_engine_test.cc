#include "server/engines/sgbm_engine.h"

#include <gtest/gtest.h>

#include <opencv2/imgproc.hpp>

#include "tests/support/aloe.h"

namespace depth::server {
namespace {

std::unique_ptr<StereoEngine> MakeEngine(SgbmOptions options = {}) {
  auto factory = SgbmEngineFactory::Create(options);
  EXPECT_TRUE(factory.ok());
  auto engine = (*factory)->CreateInstance();
  EXPECT_TRUE(engine.ok());
  return std::move(*engine);
}

TEST(SgbmEngineTest, MeetsTheAloeAccuracyTargets) {
  testing::AloePair aloe;
  if (!testing::LoadAloe(&aloe)) GTEST_SKIP() << "opencv-doc's Aloe pair is not installed";
  ASSERT_EQ(aloe.left_rgb.size(), cv::Size(1282, 1110));
  auto engine = MakeEngine();
  StereoInput input{aloe.left_rgb, aloe.right_rgb};
  const StereoInput* batch[] = {&input};
  absl::StatusOr<std::vector<StereoOutput>> out = engine->Run(batch);
  ASSERT_TRUE(out.ok()) << out.status();
  const StereoOutput& result = (*out)[0];
  ASSERT_EQ(result.disparity.size(), aloe.left_rgb.size());
  const testing::Bad2 bad2 =
      testing::MeasureBad2(result.disparity, result.confidence, aloe.ground_truth);
  RecordProperty("bad2_all_percent", std::to_string(bad2.all_percent));
  EXPECT_LE(bad2.confident_percent, 5.0);
  EXPECT_GE(bad2.coverage_percent, 60.0);
  EXPECT_LE(bad2.all_percent, 35.0);
  double lo, hi;
  cv::minMaxLoc(result.confidence, &lo, &hi);
  EXPECT_GE(lo, 0.0);
  EXPECT_LE(hi, 1.0);
}

TEST(SgbmEngineTest, RecoversAKnownShiftAndHolesHaveZeroConfidence) {
  cv::Mat texture(96, 160, CV_8UC3);
  cv::RNG rng(7);
  rng.fill(texture, cv::RNG::UNIFORM, 0, 255);
  cv::GaussianBlur(texture, texture, cv::Size(3, 3), 0);
  // left(x) = texture(x), right(x) = texture(x + 12): disparity 12 everywhere.
  const int shift = 12;
  auto engine = MakeEngine();
  StereoInput input;
  input.left_rgb = texture.colRange(0, texture.cols - shift).clone();
  input.right_rgb = texture.colRange(shift, texture.cols).clone();
  const StereoInput* batch[] = {&input};
  auto out = engine->Run(batch);
  ASSERT_TRUE(out.ok());
  const cv::Mat& d = (*out)[0].disparity;
  const cv::Mat& c = (*out)[0].confidence;
  int good = 0, total = 0;
  for (int y = 8; y < d.rows - 8; ++y) {
    for (int x = shift + 8; x < d.cols - 8; ++x) {
      ++total;
      good += std::abs(d.at<float>(y, x) - shift) <= 1.0f;
      if (d.at<float>(y, x) <= 0) EXPECT_EQ(c.at<float>(y, x), 0.0f);
    }
  }
  EXPECT_GT(good, total * 9 / 10);
}

TEST(SgbmEngineTest, BatchedResultsEqualSingleResults) {
  cv::Mat a(64, 96, CV_8UC3), b(64, 96, CV_8UC3);
  cv::randu(a, 0, 255);
  cv::randu(b, 0, 255);
  auto engine = MakeEngine();
  StereoInput first{a, b}, second{b, a};
  const StereoInput* pair[] = {&first, &second};
  auto together = engine->Run(pair);
  const StereoInput* alone[] = {&second};
  auto single = engine->Run(alone);
  ASSERT_TRUE(together.ok() && single.ok());
  EXPECT_EQ(cv::norm((*together)[1].disparity, (*single)[0].disparity, cv::NORM_INF), 0.0);
  EXPECT_EQ(cv::norm((*together)[1].confidence, (*single)[0].confidence, cv::NORM_INF), 0.0);
}

// left(x) = texture(x), right(x) = texture(x + shift).
void ShiftedPair(int shift, int width, StereoInput* input) {
  cv::Mat texture(64, width + shift, CV_8UC3);
  cv::RNG rng(11);
  rng.fill(texture, cv::RNG::UNIFORM, 0, 255);
  cv::GaussianBlur(texture, texture, cv::Size(3, 3), 0);
  input->left_rgb = texture.colRange(0, width).clone();
  input->right_rgb = texture.colRange(shift, width + shift).clone();
}

double FractionNear(const cv::Mat& d, float expected, int margin) {
  int good = 0, total = 0;
  for (int y = 8; y < d.rows - 8; ++y) {
    for (int x = margin; x < d.cols - 8; ++x) {
      ++total;
      good += std::abs(d.at<float>(y, x) - expected) <= 1.0f;
    }
  }
  return double(good) / total;
}

TEST(SgbmEngineTest, GrayPairsMatchLikeTheirRgb) {
  StereoInput rgb;
  ShiftedPair(10, 128, &rgb);
  StereoInput gray8, gray16;
  cv::cvtColor(rgb.left_rgb, gray8.left_rgb, cv::COLOR_RGB2GRAY);
  cv::cvtColor(rgb.right_rgb, gray8.right_rgb, cv::COLOR_RGB2GRAY);
  // 12 significant bits in 16, as IR cameras send: stretched jointly to 8.
  gray8.left_rgb.convertTo(gray16.left_rgb, CV_16U, 16);
  gray8.right_rgb.convertTo(gray16.right_rgb, CV_16U, 16);
  auto engine = MakeEngine();
  const StereoInput* batch[] = {&rgb, &gray8, &gray16};
  auto out = engine->Run(batch);
  ASSERT_TRUE(out.ok()) << out.status();
  EXPECT_EQ(cv::norm((*out)[0].disparity, (*out)[1].disparity, cv::NORM_INF), 0.0);
  EXPECT_GT(FractionNear((*out)[2].disparity, 10, 24), 0.9);
}

TEST(SgbmEngineTest, RequestedSearchRangeReachesLargeDisparities) {
  // 48 px at 128 wide: beyond the default quarter of the width (32).
  StereoInput input;
  ShiftedPair(48, 128, &input);
  auto engine = MakeEngine();
  const StereoInput* batch[] = {&input};
  auto short_range = engine->Run(batch);
  input.max_disparity = 50;  // rounded up to 64
  auto long_range = engine->Run(batch);
  ASSERT_TRUE(short_range.ok() && long_range.ok());
  EXPECT_LT(FractionNear((*short_range)[0].disparity, 48, 56), 0.1);
  EXPECT_GT(FractionNear((*long_range)[0].disparity, 48, 56), 0.9);
}

TEST(SgbmEngineTest, RightViewAndStereoConfidenceFromTheLeftRightCheck) {
  StereoInput input;
  ShiftedPair(12, 160, &input);
  auto engine = MakeEngine();
  const StereoInput* batch[] = {&input};
  auto plain = engine->Run(batch);
  ASSERT_TRUE(plain.ok());
  EXPECT_TRUE((*plain)[0].disparity_right.empty());
  EXPECT_TRUE((*plain)[0].stereo_confidence.empty());
  input.want_right_view = true;
  auto both = engine->Run(batch);
  ASSERT_TRUE(both.ok());
  const StereoOutput& o = (*both)[0];
  ASSERT_EQ(o.disparity_right.size(), o.disparity.size());
  // The right view sees the same 12 px shift; its left edge has no match.
  int good = 0, total = 0;
  for (int y = 8; y < o.disparity_right.rows - 8; ++y) {
    for (int x = 8; x < o.disparity_right.cols - 20; ++x) {
      ++total;
      good += std::abs(o.disparity_right.at<float>(y, x) - 12) <= 1.0f;
    }
  }
  EXPECT_GT(good, total * 9 / 10);
  double lo;
  cv::minMaxLoc(o.disparity_right, &lo);
  EXPECT_GE(lo, 0.0);
  EXPECT_EQ(cv::norm(o.stereo_confidence, o.confidence, cv::NORM_INF), 0.0);
  EXPECT_EQ(cv::norm(o.disparity, (*plain)[0].disparity, cv::NORM_INF), 0.0);
}

TEST(SgbmEngineTest, CreateValidatesOptions) {
  SgbmOptions even;
  even.block_size = 4;
  EXPECT_EQ(SgbmEngineFactory::Create(even).status().code(), absl::StatusCode::kInvalidArgument);
  SgbmOptions range;
  range.max_disparity_fraction = 0;
  EXPECT_EQ(SgbmEngineFactory::Create(range).status().code(), absl::StatusCode::kInvalidArgument);
}

// Whatever size a request may carry (the codec only bounds it from above),
// the engine computes it or says why; it never fails as an internal error.
TEST(SgbmEngineTest, TinyPairsAndWideSearchRangesNeverFailAsInternal) {
  std::unique_ptr<StereoEngine> engine = MakeEngine();
  for (const cv::Size size : {cv::Size(1, 1), cv::Size(2, 2), cv::Size(3, 7), cv::Size(7, 3),
                              cv::Size(16, 1), cv::Size(1, 16)}) {
    for (int max_disparity : {0, 16, 256}) {
      StereoInput input;
      input.left_rgb = cv::Mat(size, CV_8UC3, cv::Scalar(10, 200, 90));
      input.right_rgb = input.left_rgb.clone();
      input.max_disparity = max_disparity;
      const StereoInput* batch[] = {&input};
      absl::StatusOr<std::vector<StereoOutput>> out = engine->Run(batch);
      EXPECT_NE(out.status().code(), absl::StatusCode::kInternal)
          << size << " max_disparity " << max_disparity << ": " << out.status();
      if (out.ok()) EXPECT_EQ((*out)[0].disparity.size(), size);
    }
  }
}

}  // namespace
}  // namespace depth::server
