// The server's Stereo Anywhere engine: warm start semantics and batching.
#include "server/engines/stereoanywhere_engine.h"

#include <gtest/gtest.h>
#include <torch/torch.h>

#include <cstring>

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
  options.precision = "bf16";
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
}

TEST(StereoAnywhereEngineOptionsTest, PrecisionIsValidatedAgainstTheDevice) {
  const std::string weights = testing::StereoAnywhereFixture("stereoanywhere_seeded.pth");
  if (weights.empty()) GTEST_SKIP() << "../shared/fixtures/stereoanywhere is absent: skipped";
  for (const char* precision : {"fp64", "fp16"}) {  // unknown; fp16 is CUDA only
    StereoAnywhereEngineOptions options;
    options.weights = weights;
    options.precision = precision;
    const auto factory = CreateStereoAnywhereEngine(options);
    EXPECT_EQ(factory.status().code(), absl::StatusCode::kInvalidArgument) << precision;
    EXPECT_NE(factory.status().message().find("--precision"), std::string::npos) << precision;
  }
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
  ExpectNoiseEqual(warmed.confidence, reference.confidence, "confidence");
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
  ExpectNoiseEqual(cut.confidence, plain.confidence, "confidence");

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
  EXPECT_TRUE(factory_->EstimateCompute(150, 100, 1, 4).has_value());
  EXPECT_FALSE(factory_->EstimateCompute(150, 100, 2, 4).has_value());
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
