// The server's Stereo Anywhere engine: warm start semantics and batching.
#include "server/engines/stereoanywhere_engine.h"

#include <gtest/gtest.h>
#include <torch/torch.h>

#include <cstring>
#include <string>

#include <opencv2/core.hpp>
#include <opencv2/imgproc.hpp>

#include "absl/time/clock.h"
#include "model/checkpoint/checkpoint.h"
#include "tests/support/fixtures.h"
#include "tests/support/float_noise.h"

namespace depth::server {
namespace {

cv::Mat ImageOf(const torch::Tensor& chw) {
  torch::Tensor hwc = chw[0].permute({1, 2, 0}).contiguous();
  cv::Mat out(int(hwc.size(0)), int(hwc.size(1)), CV_8UC3);
  std::memcpy(out.data, hwc.data_ptr<uint8_t>(), out.total() * 3);
  return out;
}

// Within float noise of `expected` (tests/support/float_noise.h).
void ExpectNoiseEqual(const cv::Mat& actual, const cv::Mat& expected, const char* name) {
  EXPECT_LE(cv::norm(actual, expected, cv::NORM_INF),
            testing::FloatNoise(cv::norm(expected, cv::NORM_INF)))
      << name;
}

cv::Mat MapOf(const torch::Tensor& b1hw) {
  torch::Tensor m = b1hw.reshape({b1hw.size(-2), b1hw.size(-1)}).contiguous();
  cv::Mat out(int(m.size(0)), int(m.size(1)), CV_32F);
  std::memcpy(out.data, m.data_ptr<float>(), out.total() * 4);
  return out;
}

class StereoAnywhereEngineTest : public ::testing::Test {
 protected:
  void SetUp() override {
    const std::string weights = testing::StereoAnywhereFixture("stereoanywhere_seeded.pth");
    const std::string pipeline = testing::StereoAnywhereFixture("pipeline_shared.safetensors");
    if (weights.empty() || pipeline.empty()) {
      GTEST_SKIP() << "../shared/fixtures/stereoanywhere is absent (a fresh clone): skipped";
    }
    const model::NamedTensors fixture = model::ReadSafetensors(pipeline).tensors;
    input_.left_rgb = ImageOf(fixture.at("left_u8"));
    input_.right_rgb = ImageOf(fixture.at("right_u8"));
    input_.mono_left = MapOf(fixture.at("mono_left"));
    input_.mono_right = MapOf(fixture.at("mono_right"));
    auto factory = CreateStereoAnywhereEngine({weights});
    ASSERT_TRUE(factory.ok()) << factory.status();
    EXPECT_TRUE((*factory)->NeedsMono());
    auto engine = (*factory)->CreateInstance();
    ASSERT_TRUE(engine.ok());
    factory_ = std::move(*factory);
    engine_ = std::move(*engine);
  }

  StereoOutput RunOne(const StereoInput& input) {
    const StereoInput* batch[] = {&input};
    auto out = engine_->Run(batch);
    EXPECT_TRUE(out.ok()) << out.status();
    return (*out)[0];
  }

  StereoInput input_;
  std::unique_ptr<StereoEngineFactory> factory_;
  std::unique_ptr<StereoEngine> engine_;
};

TEST_F(StereoAnywhereEngineTest, Bf16PrecisionIsReportedAndStaysNearFp32) {
  StereoAnywhereEngineOptions options;
  options.weights = testing::StereoAnywhereFixture("stereoanywhere_seeded.pth");
  options.compute.precision = model::Precision::kBFloat16;
  auto factory = CreateStereoAnywhereEngine(options);
  ASSERT_TRUE(factory.ok()) << factory.status();
  EXPECT_EQ((*factory)->Identity().dtype, "bfloat16");
  EXPECT_EQ(factory_->Identity().dtype, "float32");
  auto engine = (*factory)->CreateInstance();
  ASSERT_TRUE(engine.ok());
  StereoInput input = input_;
  input.iterations = 4;
  const StereoInput* batch[] = {&input};
  auto bf16 = (*engine)->Run(batch);
  ASSERT_TRUE(bf16.ok()) << bf16.status();
  const StereoOutput fp32 = RunOne(input);
  const double max_diff = cv::norm((*bf16)[0].disparity, fp32.disparity, cv::NORM_INF);
  EXPECT_GT(max_diff, 0);
  EXPECT_LE(max_diff, 0.25);
  // Admission counts autocast's 16-bit weight copies: 2 bytes for each of the
  // seeded network's 11.5 million weights (its checkpoint: 45.9 MB of fp32).
  const int64_t copies = *(*factory)->EstimatePeakBytes(512, 256, 1, input) -
                         *factory_->EstimatePeakBytes(512, 256, 1, input);
  EXPECT_GT(copies, 20'000'000);
  EXPECT_LT(copies, 23'000'000);
}

// Unknown precision names are refused by ParseComputePrecision
// (tests/server/engines/compute_options_test.cc).
TEST(StereoAnywhereEngineOptionsTest, PrecisionIsValidatedAgainstTheDevice) {
  const std::string weights = testing::StereoAnywhereFixture("stereoanywhere_seeded.pth");
  if (weights.empty()) GTEST_SKIP() << "../shared/fixtures/stereoanywhere is absent: skipped";
  StereoAnywhereEngineOptions options;
  options.weights = weights;
  options.compute.precision = model::Precision::kFloat16;  // CUDA only
  const auto factory = CreateStereoAnywhereEngine(options);
  EXPECT_EQ(factory.status().code(), absl::StatusCode::kInvalidArgument);
  EXPECT_NE(factory.status().message().find("--precision"), std::string::npos);
}

TEST_F(StereoAnywhereEngineTest, WarmStartFromTheColdInitialisationEqualsAColdStart) {
  StereoInput cold = input_;
  cold.iterations = 3;
  const StereoOutput reference = RunOne(cold);
  EXPECT_EQ(reference.iterations_run, 3);

  // After 0 iterations the engine state is the cold start's initialisation.
  StereoInput zero = input_;
  zero.iterations = 0;
  const StereoOutput initial = RunOne(zero);
  ASSERT_EQ(initial.disparity_low.size(), cv::Size(160 / 4, 128 / 4));

  StereoInput warm = input_;
  warm.iterations = 3;
  warm.initial_disparity_low = initial.disparity_low;
  const StereoOutput warmed = RunOne(warm);
  ExpectNoiseEqual(warmed.disparity, reference.disparity, "disparity");
  // Confidence is fixed before refinement; the refined state can differ.
  ExpectNoiseEqual(warmed.disparity_low, reference.disparity_low, "disparity_low");
}

// A fixture file of REFERENCE.md sections 7, 8 or 10 (H x W maps).
model::NamedTensors ReadFixture(const std::string& name) {
  return model::ReadSafetensors(testing::StereoAnywhereFixture(name)).tensors;
}

cv::Mat GrayOf(const torch::Tensor& hw) {
  const torch::Tensor bytes = hw.contiguous();
  cv::Mat out(int(bytes.size(0)), int(bytes.size(1)), CV_8UC1);
  std::memcpy(out.data, bytes.data_ptr<uint8_t>(), out.total());
  return out;
}

void ExpectNear(const cv::Mat& actual, const torch::Tensor& expected, double tolerance,
                const std::string& name) {
  ASSERT_FALSE(actual.empty()) << name;
  const double diff = cv::norm(actual, MapOf(expected), cv::NORM_INF);
  EXPECT_LE(diff, tolerance) << name;
}

TEST_F(StereoAnywhereEngineTest, GrayPairsTakeTheOneChannelPathAt8And16Bits) {
  if (testing::StereoAnywhereFixture("gray_shared.safetensors").empty()) {
    GTEST_SKIP() << "gray_shared.safetensors is absent";
  }
  const model::NamedTensors gray = ReadFixture("gray_shared.safetensors");
  StereoInput input;
  input.left_rgb = GrayOf(gray.at("left_gray_u8"));
  input.right_rgb = GrayOf(gray.at("right_gray_u8"));
  input.mono_left = MapOf(gray.at("mono_left"));
  input.mono_right = MapOf(gray.at("mono_right"));
  input.iterations = 8;
  StereoInput wide = input;  // the same values at 16 bits: x * 257 / 65535 = x / 255
  input.left_rgb.convertTo(wide.left_rgb, CV_16UC1, 257);
  input.right_rgb.convertTo(wide.right_rgb, CV_16UC1, 257);
  for (const StereoInput* pair : {&input, &wide}) {
    const StereoOutput out = RunOne(*pair);
    ExpectNear(out.disparity, gray.at("disparity"), 2e-3, "disparity");
    ExpectNear(out.confidence, gray.at("confidence"), 5e-5, "confidence");
    ExpectNear(out.scaled_mono_left, gray.at("scaled_mono_left"), 2e-3, "scaled_mono_left");
    ExpectNear(out.scaled_mono_right, gray.at("scaled_mono_right"), 2e-3, "scaled_mono_right");
  }
}

TEST_F(StereoAnywhereEngineTest, AGrayImageBesideAColourOneIsInvalid) {
  StereoInput input = input_;
  cv::cvtColor(input_.right_rgb, input.right_rgb, cv::COLOR_RGB2GRAY);
  input.iterations = 1;
  const StereoInput* batch[] = {&input};
  const auto out = engine_->Run(batch);
  EXPECT_EQ(out.status().code(), absl::StatusCode::kInvalidArgument) << out.status();
}

TEST_F(StereoAnywhereEngineTest, RightViewAndStereoConfidenceMatchTheReference) {
  if (testing::StereoAnywhereFixture("lr_shared.safetensors").empty()) {
    GTEST_SKIP() << "lr_shared.safetensors is absent";
  }
  const model::NamedTensors lr = ReadFixture("lr_shared.safetensors");
  StereoInput input = input_;
  input.iterations = 8;
  input.want_right_view = true;
  const StereoOutput out = RunOne(input);
  ExpectNear(out.disparity_right, lr.at("disparity_right"), 2e-3, "disparity_right");
  ExpectNear(out.stereo_confidence, lr.at("stereo_confidence"), 1e-3, "stereo_confidence");
  EXPECT_EQ(out.iterations_run, 8);
  // Not asked for, not computed.
  input.want_right_view = false;
  input.iterations = 1;
  const StereoOutput plain = RunOne(input);
  EXPECT_TRUE(plain.disparity_right.empty());
  EXPECT_TRUE(plain.stereo_confidence.empty());
}

TEST_F(StereoAnywhereEngineTest, VolDownsampleMatchesTheReferenceAndIsValidated) {
  if (testing::StereoAnywhereFixture("voldown1_shared.safetensors").empty()) {
    GTEST_SKIP() << "voldown1_shared.safetensors is absent";
  }
  const model::NamedTensors voldown = ReadFixture("voldown1_shared.safetensors");
  StereoInput input = input_;
  input.iterations = 8;
  input.vol_downsample = 1;
  const StereoOutput out = RunOne(input);
  ExpectNear(out.disparity, voldown.at("disparity"), 2e-3, "disparity");
  ExpectNear(out.confidence, voldown.at("confidence"), 5e-5, "confidence");
  ExpectNear(out.scaled_mono_left, voldown.at("scaled_mono_left"), 2e-3, "scaled_mono_left");

  input.vol_downsample = 3;  // needs 256 x 256 padded; this pair pads to 128 x 160
  const StereoInput* batch[] = {&input};
  const auto refused = engine_->Run(batch);
  EXPECT_EQ(refused.status().code(), absl::StatusCode::kInvalidArgument) << refused.status();
  EXPECT_NE(refused.status().message().find("vol_downsample"), std::string::npos);
}

TEST_F(StereoAnywhereEngineTest, BatchedPairsEqualSinglePairs) {
  StereoInput a = input_, b = input_;
  a.iterations = b.iterations = 2;
  cv::flip(input_.left_rgb, b.left_rgb, 1);
  cv::flip(input_.right_rgb, b.right_rgb, 1);
  const StereoInput* batch[] = {&a, &b};
  auto together = engine_->Run(batch);
  ASSERT_TRUE(together.ok());
  const StereoOutput alone = RunOne(b);
  ExpectNoiseEqual((*together)[1].disparity, alone.disparity, "disparity");
  ExpectNoiseEqual((*together)[1].scaled_mono_left, alone.scaled_mono_left, "scaled_mono_left");
}

TEST_F(StereoAnywhereEngineTest, ABudgetCutRunEqualsARunAskedForThatManyIterations) {
  StereoInput budgeted = input_;
  budgeted.iterations = 8;
  budgeted.min_iterations = 2;
  budgeted.deadline = absl::Now() + absl::Milliseconds(1);  // gone after the encoders
  const StereoOutput cut = RunOne(budgeted);
  EXPECT_EQ(cut.iterations_run, 2);
  EXPECT_TRUE(cut.budget_cut);

  StereoInput asked = input_;
  asked.iterations = 2;
  const StereoOutput plain = RunOne(asked);
  EXPECT_FALSE(plain.budget_cut);
  ExpectNoiseEqual(cut.disparity, plain.disparity, "disparity");
  ExpectNoiseEqual(cut.disparity_low, plain.disparity_low, "disparity_low");

  StereoInput generous = input_;
  generous.iterations = 3;
  generous.min_iterations = 1;
  generous.deadline = absl::Now() + absl::Hours(1);
  const StereoOutput full = RunOne(generous);
  EXPECT_EQ(full.iterations_run, 3);
  EXPECT_FALSE(full.budget_cut);
  // One more iteration moves the estimate far beyond that noise.
  EXPECT_GT(cv::norm(full.disparity, plain.disparity, cv::NORM_INF),
            100 * testing::FloatNoise(cv::norm(plain.disparity, cv::NORM_INF)));
  // The estimate is known now for this size.
  EXPECT_TRUE(factory_->EstimateCompute(150, 100, 1, 4, input_).has_value());
  EXPECT_FALSE(factory_->EstimateCompute(150, 100, 2, 4, input_).has_value());
  // Neither a right-view run (twice the network's batch) nor another
  // vol_downsample costs what this one did.
  StereoInput right_view = input_;
  right_view.want_right_view = true;
  EXPECT_FALSE(factory_->EstimateCompute(150, 100, 1, 4, right_view).has_value());
  StereoInput coarser = input_;
  coarser.vol_downsample = 1;
  EXPECT_FALSE(factory_->EstimateCompute(150, 100, 1, 4, coarser).has_value());
}

TEST_F(StereoAnywhereEngineTest, ABatchObeysItsTightestBudget) {
  StereoInput tight = input_, loose = input_;
  tight.iterations = loose.iterations = 6;
  tight.min_iterations = loose.min_iterations = 1;
  tight.deadline = absl::Now() + absl::Milliseconds(1);
  const StereoInput* batch[] = {&loose, &tight};
  auto out = engine_->Run(batch);
  ASSERT_TRUE(out.ok());
  for (const StereoOutput& o : *out) {
    EXPECT_EQ(o.iterations_run, 1);
    EXPECT_TRUE(o.budget_cut);
  }
}

}  // namespace
}  // namespace depth::server
