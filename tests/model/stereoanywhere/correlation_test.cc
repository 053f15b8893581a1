#include "model/stereoanywhere/correlation.h"

#include <cmath>
#include <limits>

#include <gtest/gtest.h>
#include <torch/torch.h>

namespace depth::model {
namespace {

TEST(RowCorrelationTest, IsTheScaledDotProductAlongRows) {
  const torch::Tensor left = torch::randn({2, 4, 3, 5});
  const torch::Tensor right = torch::randn({2, 4, 3, 6});
  const torch::Tensor corr = RowCorrelation(left, right);
  ASSERT_EQ(corr.sizes(), (std::vector<int64_t>{2, 1, 3, 5, 6}));
  const float expected =
      (left.index({1, torch::indexing::Slice(), 2, 4}) *
       right.index({1, torch::indexing::Slice(), 2, 3}))
          .sum()
          .item<float>() /
      2.0f;
  EXPECT_NEAR(corr.index({1, 0, 2, 4, 3}).item<float>(), expected, 1e-5);
}

// The official lookup: grid_sample (align_corners, zero padding) per level.
torch::Tensor GridSampleLookup(const torch::Tensor& volume, const torch::Tensor& x,
                               int64_t levels, int64_t radius) {
  const int64_t b = x.size(0), h = x.size(2), w = x.size(3);
  torch::Tensor level = volume.reshape({b * h * w, 1, 1, volume.size(4)});
  const torch::Tensor dx = torch::linspace(-radius, radius, 2 * radius + 1).view({1, 1, -1, 1});
  std::vector<torch::Tensor> out;
  for (int64_t i = 0; i < levels; ++i) {
    if (i > 0) level = torch::avg_pool2d(level, {1, 2}, {1, 2});
    const torch::Tensor x0 = dx + x.reshape({b * h * w, 1, 1, 1}) / (1 << i);
    const torch::Tensor grid =
        torch::cat({2 * x0 / (level.size(3) - 1) - 1, torch::zeros_like(x0)}, -1);
    out.push_back(torch::grid_sampler(level, grid, 0, 0, true).view({b, h, w, -1}));
  }
  return torch::cat(out, -1).permute({0, 3, 1, 2});
}

TEST(CorrelationPyramidTest, MatchesGridSampleIncludingOutsideTheVolume) {
  torch::manual_seed(3);
  const torch::Tensor volume = torch::randn({2, 1, 3, 5, 24});
  // Matches inside, near the borders and far outside the 24 columns.
  const torch::Tensor x = torch::rand({2, 1, 3, 5}) * 40 - 8;
  const CorrelationPyramid pyramid(volume, 4, 4);
  const torch::Tensor got = pyramid.Lookup(x);
  ASSERT_EQ(got.sizes(), (std::vector<int64_t>{2, 36, 3, 5}));
  EXPECT_LE((got - GridSampleLookup(volume, x, 4, 4)).abs().max().item<float>(), 1e-5);
}

TEST(CorrelationPyramidTest, IntegerMatchesReadTheVolume) {
  const torch::Tensor volume = torch::arange(8, torch::kFloat).view({1, 1, 1, 1, 8});
  const CorrelationPyramid pyramid(volume, 2, 1);
  const torch::Tensor got = pyramid.Lookup(torch::full({1, 1, 1, 1}, 2.0f)).flatten();
  // Level 0 at 1, 2, 3; level 1 (pairs averaged: 0.5, 2.5, 4.5, 6.5) at 0, 1, 2.
  EXPECT_TRUE(torch::allclose(got, torch::tensor({1.0f, 2.0f, 3.0f, 0.5f, 2.5f, 4.5f})));
}

// The CPU pass is the tensor operations' arithmetic bit for bit, on
// fractional, integer and far-outside matches, and over several threads.
TEST(CorrelationPyramidTest, CpuPassEqualsTheTensorOperationsBitForBit) {
  torch::manual_seed(4);
  const torch::Tensor volume = torch::randn({2, 1, 7, 33, 64});
  torch::Tensor x = torch::rand({2, 1, 7, 33}) * 90 - 13;
  x.index_put_({0, 0, 0}, torch::arange(33, torch::kFloat) - 1);  // integers, borders
  const CorrelationPyramid pyramid(volume, 4, 4);
  const torch::Tensor got = pyramid.Lookup(x);
  const torch::Tensor expected = pyramid.LookupWithTensorOps(x);
  ASSERT_EQ(got.sizes(), expected.sizes());
  ASSERT_EQ(got.strides(), expected.strides());
  EXPECT_TRUE(torch::equal(got, expected));
}

// A match that is not finite samples NaN and reads nothing outside the volume.
TEST(CorrelationPyramidTest, NonFiniteMatchesGiveNaNSamples) {
  const torch::Tensor volume = torch::randn({1, 1, 1, 3, 16});
  const CorrelationPyramid pyramid(volume, 2, 2);
  const float inf = std::numeric_limits<float>::infinity();
  const torch::Tensor got =
      pyramid.Lookup(torch::tensor({std::nanf(""), inf, 5.0f}).view({1, 1, 1, 3}));
  EXPECT_TRUE(got.select(3, 0).isnan().all().item<bool>());
  EXPECT_TRUE(got.select(3, 1).isnan().all().item<bool>());
  const CorrelationPyramid finite_row(volume.narrow(3, 2, 1), 2, 2);
  EXPECT_TRUE(torch::equal(got.narrow(3, 2, 1),
                           finite_row.LookupWithTensorOps(torch::full({1, 1, 1, 1}, 5.0f))));
}

}  // namespace
}  // namespace depth::model
