#include "model/stereoanywhere/guidance.h"

#include <gtest/gtest.h>
#include <torch/torch.h>

namespace depth::model {
namespace {

// A volume peaked at right pixel j - disparity for every left pixel j.
torch::Tensor PeakedVolume(int64_t width, int64_t disparity) {
  torch::Tensor volume = torch::zeros({1, 1, 2, width, width});
  for (int64_t j = disparity; j < width; ++j) {
    volume.index_put_({0, 0, torch::indexing::Slice(), j, j - disparity}, 50.0f);
  }
  return volume;
}

TEST(GuidanceTest, DisparitiesAndConfidenceOfAPeakedVolume) {
  const torch::Tensor volume = PeakedVolume(12, 3);
  const torch::Tensor left = LeftDisparity(volume);
  ASSERT_EQ(left.sizes(), (std::vector<int64_t>{1, 1, 2, 12}));
  using torch::indexing::Slice;
  EXPECT_TRUE(torch::allclose(left.index({Slice(), Slice(), Slice(), Slice(3)}),
                              torch::full({1, 1, 2, 9}, 3.0f), 1e-4, 1e-4));
  EXPECT_TRUE(torch::allclose(RightDisparity(volume).index({Slice(), Slice(), Slice(), Slice(0, 9)}),
                              torch::full({1, 1, 2, 9}, 3.0f), 1e-4, 1e-4));
  // Peaked rows are certain, flat ones (left pixels 0..2) are not.
  const torch::Tensor confidence = LeftEntropyConfidence(volume);
  EXPECT_GT(confidence.index({0, 0, 0, 5}).item<float>(), 0.99f);
  EXPECT_LT(confidence.index({0, 0, 0, 1}).item<float>(), 0.01f);
}

TEST(GuidanceTest, SoftLeftRightCheckIsOneForConsistentPairs) {
  const torch::Tensor disparity = torch::full({1, 1, 4, 16}, 2.0f);
  const auto [left, right] = SoftLeftRightCheck(disparity, disparity, 1.0);
  // Away from the borders the warped maps agree: softplus(1) / log(1 + e) = 1.
  using torch::indexing::Slice;
  EXPECT_NEAR(left.index({0, 0, 1, 8}).item<float>(), 1.0f, 1e-5);
  EXPECT_NEAR(right.index({0, 0, 1, 8}).item<float>(), 1.0f, 1e-5);
  const auto [inconsistent, unused] =
      SoftLeftRightCheck(disparity, torch::full({1, 1, 4, 16}, 9.0f), 1.0);
  EXPECT_LT(inconsistent.index({0, 0, 1, 12}).item<float>(), 0.01f);
}

TEST(GuidanceTest, FitScaleShiftRecoversAnAffineMapPerPair) {
  torch::manual_seed(1);
  const torch::Tensor mono = torch::rand({2, 2, 8, 8});
  const torch::Tensor scale = torch::tensor({3.0f, 0.5f}).view({2, 1, 1, 1});
  const torch::Tensor shift = torch::tensor({1.0f, 2.0f}).view({2, 1, 1, 1});
  const auto [fit_scale, fit_shift] =
      FitScaleShift(mono, scale * mono + shift, torch::rand({2, 2, 8, 8}));
  EXPECT_TRUE(torch::allclose(fit_scale, torch::tensor({3.0f, 0.5f}), 1e-4, 1e-4));
  EXPECT_TRUE(torch::allclose(fit_shift, torch::tensor({1.0f, 2.0f}), 1e-4, 1e-4));
}

// lstsq as the reference calls it (CPU: the minimum-norm solution when the
// system is rank deficient).
std::pair<float, float> LstsqScaleShift(const torch::Tensor& mono, const torch::Tensor& disparity,
                                        const torch::Tensor& confidence) {
  const torch::Tensor d = torch::relu(disparity.flatten());
  const torch::Tensor inliers = (torch::quantile(d, 0.2) <= d) & (d <= torch::quantile(d, 0.9));
  const torch::Tensor w = torch::sqrt(torch::abs(confidence.flatten().masked_select(inliers)) * 0.9 + 0.1);
  const torch::Tensor a =
      torch::stack({torch::abs(mono.flatten().masked_select(inliers)) * w, w}, -1);
  const torch::Tensor rhs = (torch::abs(d.masked_select(inliers)) * w).unsqueeze(-1);
  const torch::Tensor x = std::get<0>(torch::linalg_lstsq(a.unsqueeze(0), rhs.unsqueeze(0))).view({2});
  return {x[0].item<float>(), x[1].item<float>()};
}

TEST(GuidanceTest, FitScaleShiftMatchesLstsqOnNoisyData) {
  torch::manual_seed(3);
  const torch::Tensor mono = torch::rand({1, 2, 16, 32});
  const torch::Tensor disparity = 40 * mono + 3 + torch::randn({1, 2, 16, 32});
  const torch::Tensor confidence = torch::rand({1, 2, 16, 32});
  const auto [scale, shift] = FitScaleShift(mono, disparity, confidence);
  const auto [expected_scale, expected_shift] = LstsqScaleShift(mono, disparity, confidence);
  EXPECT_NEAR(scale.item<float>(), expected_scale, 1e-4 * std::abs(expected_scale));
  EXPECT_NEAR(shift.item<float>(), expected_shift, 1e-3);
}

// A blank wall: the mono map is constant, the system rank one. The answer is
// finite and lstsq's minimum-norm one, on every device.
TEST(GuidanceTest, AConstantMonoMapGivesTheMinimumNormFit) {
  torch::manual_seed(4);
  const torch::Tensor mono = torch::full({2, 2, 8, 8}, 0.5f);
  const torch::Tensor disparity = 10 + 4 * torch::rand({2, 2, 8, 8});
  const torch::Tensor confidence = torch::rand({2, 2, 8, 8});
  const auto [scale, shift] = FitScaleShift(mono, disparity, confidence);
  ASSERT_TRUE(torch::isfinite(scale).all().item<bool>());
  ASSERT_TRUE(torch::isfinite(shift).all().item<bool>());
  for (int64_t b = 0; b < 2; ++b) {
    const auto [expected_scale, expected_shift] =
        LstsqScaleShift(mono[b], disparity[b], confidence[b]);
    EXPECT_NEAR(scale[b].item<float>(), expected_scale, 1e-4) << b;
    EXPECT_NEAR(shift[b].item<float>(), expected_shift, 1e-4) << b;
    // Minimum norm along (0.5, 1): scale = shift / 2.
    EXPECT_NEAR(scale[b].item<float>(), shift[b].item<float>() / 2, 1e-4) << b;
  }
  // Nothing but zeros: no inliers beyond one value, still finite.
  const auto [zero_scale, zero_shift] =
      FitScaleShift(torch::zeros({1, 1, 4, 4}), torch::zeros({1, 1, 4, 4}), torch::ones({1, 1, 4, 4}));
  EXPECT_EQ(zero_scale.item<float>(), 0.0f);
  EXPECT_EQ(zero_shift.item<float>(), 0.0f);
}

TEST(GuidanceTest, DepthBinsPartitionTheUnitInterval) {
  const torch::Tensor depth = torch::rand({1, 1, 5, 7}) * 0.999;
  const torch::Tensor bins = DepthBins(depth, 8);
  ASSERT_EQ(bins.sizes(), (std::vector<int64_t>{1, 8, 5, 7}));
  EXPECT_TRUE(torch::equal(bins.sum(1), torch::ones({1, 5, 7})));
}

TEST(GuidanceTest, NormalsOfAPlaneAreConstantAndUnit) {
  // depth = 0.1 x: central differences 0.2 per pixel, times gain 5.
  const torch::Tensor depth = (0.1 * torch::arange(6, torch::kFloat)).view({1, 1, 1, 6}).expand({1, 1, 4, 6});
  const torch::Tensor normals = EstimateNormals(depth.contiguous(), 5.0);
  const float norm = std::sqrt(1.0f + 1.0f);
  EXPECT_NEAR(normals.index({0, 0, 2, 3}).item<float>(), -1.0f / norm, 1e-5);
  EXPECT_NEAR(normals.index({0, 1, 2, 3}).item<float>(), 0.0f, 1e-5);
  EXPECT_NEAR(normals.index({0, 2, 2, 3}).item<float>(), 1.0f / norm, 1e-5);
}

TEST(GuidanceTest, TruncationVolumeIsOneWithoutMirrors) {
  const torch::Tensor disparity = torch::full({1, 1, 2, 6}, 2.0f);
  EXPECT_TRUE(torch::equal(TruncationVolume(disparity, torch::zeros({1, 1, 2, 6}), 0.9),
                           torch::ones({1, 1, 2, 6, 6})));
  const torch::Tensor attenuated = TruncationVolume(disparity, torch::ones({1, 1, 2, 6}), 0.9);
  // Left pixel 5 matches right pixel 3: farther matches (k > 3) are attenuated.
  EXPECT_GT(attenuated.index({0, 0, 0, 5, 0}).item<float>(), 0.99f);
  EXPECT_LT(attenuated.index({0, 0, 0, 5, 5}).item<float>(), 0.92f);
}

TEST(GuidanceTest, ConvexUpsamplingOfAConstantFlowIsScaled) {
  const torch::Tensor flow = torch::full({1, 1, 3, 5}, 1.5f);
  const torch::Tensor mask = torch::randn({1, 9 * 16, 3, 5});
  const torch::Tensor up = ConvexUpsample(flow, mask, 4);
  ASSERT_EQ(up.sizes(), (std::vector<int64_t>{1, 1, 12, 20}));
  // Interior pixels only: the zero padding of the border neighbours pulls down.
  using torch::indexing::Slice;
  EXPECT_TRUE(torch::allclose(up.index({Slice(), Slice(), Slice(4, 8), Slice(4, 16)}),
                              torch::full({1, 1, 4, 12}, 6.0f), 1e-5, 1e-5));
}

}  // namespace
}  // namespace depth::model
