#include "model/stereoanywhere/hourglass.h"

#include <tuple>

#include <gtest/gtest.h>
#include <torch/torch.h>

namespace depth::model {
namespace {

// The pointwise (1 x 1 x 1) kernel taken as a product over the voxels gives
// the convolution's result to fp32 rounding: on a batch of two, on a
// permuted (non-contiguous) volume as the hourglass passes, for the
// 8- and 16-channel inputs of its final aggregation.
TEST(Conv3dTest, PointwiseKernelEqualsTheConvolution) {
  torch::manual_seed(4);
  torch::InferenceMode inference;
  for (const int64_t in_channels : {8, 16}) {
    const torch::Tensor volume = torch::randn({2, in_channels, 9, 5, 7}).permute({0, 1, 4, 2, 3});
    const torch::Tensor weight = torch::randn({8, in_channels, 1, 1, 1});
    const torch::Tensor out = Conv3d(volume, weight, /*stride=*/1, /*padding=*/0);
    const torch::Tensor expected =
        torch::conv3d(volume.to(torch::kDouble), weight.to(torch::kDouble));
    ASSERT_EQ(out.sizes(), expected.sizes());
    EXPECT_TRUE(out.is_contiguous());
    EXPECT_LT((out.to(torch::kDouble) - expected).abs().max().item<double>(), 1e-5) << in_channels;
  }
}

// Cubic kernels, and pointwise ones with a stride or padding (oneDNN's path),
// give the convolution too.
TEST(Conv3dTest, CubicKernelsStridedAndPaddedEqualTheConvolution) {
  torch::manual_seed(5);
  torch::InferenceMode inference;
  const torch::Tensor volume = torch::randn({1, 8, 8, 6, 10});
  const torch::Tensor cubic = torch::randn({4, 8, 3, 3, 3});
  const torch::Tensor pointwise = torch::randn({4, 8, 1, 1, 1});
  for (const auto& [weight, stride, padding] :
       {std::tuple{cubic, 1, 1}, std::tuple{cubic, 2, 1}, std::tuple{pointwise, 2, 0},
        std::tuple{pointwise, 1, 1}}) {
    const torch::Tensor out = Conv3d(volume, weight, stride, padding);
    const torch::Tensor expected = torch::conv3d(volume.to(torch::kDouble), weight.to(torch::kDouble),
                                                 {}, stride, padding);
    ASSERT_EQ(out.sizes(), expected.sizes());
    EXPECT_LT((out.to(torch::kDouble) - expected).abs().max().item<double>(), 1e-4);
  }
}

}  // namespace
}  // namespace depth::model
