#include "model/depth_anything_v2/softmax_rows.h"

#include <cmath>
#include <tuple>

#include <gtest/gtest.h>
#include <torch/torch.h>

namespace depth::model {
namespace {

// Softmax in double: the exact value each kernel rounds.
torch::Tensor ExactSoftmax(const torch::Tensor& rows) {
  return rows.to(torch::kDouble).softmax(-1);
}

bool OwnKernelRuns() { return SoftmaxRowsUsesOwnKernel(torch::zeros({1, 16})); }

// Widths around the 16-lane vector (tails of 1 to 15 lanes, a single column)
// and the attention's 2,739.
TEST(SoftmaxRowsTest, Fp32WithinTheRoundingOfItsInputsOnEveryWidth) {
  if (!OwnKernelRuns()) GTEST_SKIP() << "no AVX-512 on this CPU: ATen's softmax runs";
  torch::manual_seed(0);
  for (const int64_t columns : {1, 5, 15, 16, 17, 31, 33, 64, 2739}) {
    torch::Tensor rows = torch::randn({37, columns}) * 8;
    const torch::Tensor exact = ExactSoftmax(rows);
    // x - max rounded to fp32 already costs |x - max| units of roundoff (6e-8)
    // of exp's result; exp, the sum and the division a few more.
    const torch::Tensor bound =
        (rows - std::get<0>(rows.max(-1, /*keepdim=*/true))).abs().add(8).to(torch::kDouble) * 6e-8;
    SoftmaxRowsInPlace(rows);
    const torch::Tensor relative = (rows.to(torch::kDouble) - exact).abs() / exact;
    EXPECT_TRUE((relative <= bound).all().item<bool>())
        << columns << " columns: " << (relative / bound).max().item<double>() << " of the bound";
    EXPECT_LT(rows.sum(-1).sub(1).abs().max().item<double>(), 1e-5) << columns;
  }
}

// As close to the exact softmax as ATen's, absolutely and relatively.
TEST(SoftmaxRowsTest, Fp32AsCloseToExactAsAten) {
  if (!OwnKernelRuns()) GTEST_SKIP() << "no AVX-512 on this CPU: ATen's softmax runs";
  torch::manual_seed(1);
  torch::Tensor rows = torch::randn({382, 2739}) * 4;
  const torch::Tensor exact = ExactSoftmax(rows);
  const torch::Tensor aten = rows.softmax(-1);
  SoftmaxRowsInPlace(rows);
  for (const bool relative : {false, true}) {
    const auto error = [&](const torch::Tensor& result) {
      const torch::Tensor diff = (result.to(torch::kDouble) - exact).abs();
      return (relative ? diff / exact : diff).max().item<double>();
    };
    EXPECT_LE(error(rows), 1.25 * error(aten)) << (relative ? "relative" : "absolute");
  }
}

// Large gaps (exp underflows to 0), a row of equal values and one with a
// single dominant entry.
TEST(SoftmaxRowsTest, Fp32ExtremeRows) {
  if (!OwnKernelRuns()) GTEST_SKIP() << "no AVX-512 on this CPU: ATen's softmax runs";
  torch::Tensor rows = torch::zeros({3, 40});
  rows[0] = torch::linspace(-200, 0, 40);
  rows[1].fill_(3.5);
  rows[2][7] = 1000;
  const torch::Tensor exact = ExactSoftmax(rows);
  SoftmaxRowsInPlace(rows);
  EXPECT_TRUE(torch::isfinite(rows).all().item<bool>());
  EXPECT_LT((rows.to(torch::kDouble) - exact).abs().max().item<double>(), 1e-7);
  EXPECT_FLOAT_EQ(rows[1][0].item<float>(), 1.0f / 40);
  EXPECT_EQ(rows[2][7].item<float>(), 1.0f);
  EXPECT_EQ(rows[2][0].item<float>(), 0.0f);
}

// bf16 rows are computed in fp32 and rounded once: within one bf16 rounding
// (2^-8 relative) of the exact softmax of the bf16 inputs.
TEST(SoftmaxRowsTest, Bf16RoundedOnceFromFp32) {
  if (!OwnKernelRuns()) GTEST_SKIP() << "no AVX-512 on this CPU: ATen's softmax runs";
  torch::manual_seed(2);
  for (const int64_t columns : {7, 16, 45, 2739}) {
    torch::Tensor rows = (torch::randn({19, columns}) * 4).to(torch::kBFloat16);
    const torch::Tensor exact = ExactSoftmax(rows);
    SoftmaxRowsInPlace(rows);
    ASSERT_EQ(rows.scalar_type(), torch::kBFloat16);
    const torch::Tensor relative = (rows.to(torch::kDouble) - exact).abs() / exact;
    EXPECT_LE(relative.max().item<double>(), std::ldexp(1.0, -8) * 1.01) << columns;
  }
}

// What the kernel does not take goes to ATen's softmax, with its result.
TEST(SoftmaxRowsTest, OtherLayoutsAndDtypesFallBackToAten) {
  torch::manual_seed(3);
  const torch::Tensor base = torch::randn({8, 24});
  torch::Tensor strided = base.t();  // not contiguous
  torch::Tensor doubles = base.to(torch::kDouble);
  EXPECT_FALSE(SoftmaxRowsUsesOwnKernel(strided));
  EXPECT_FALSE(SoftmaxRowsUsesOwnKernel(doubles));
  const torch::Tensor expected_strided = strided.softmax(-1);
  const torch::Tensor expected_doubles = doubles.softmax(-1);
  SoftmaxRowsInPlace(strided);
  SoftmaxRowsInPlace(doubles);
  EXPECT_TRUE(torch::equal(strided, expected_strided));
  EXPECT_TRUE(torch::equal(doubles, expected_doubles));
}

}  // namespace
}  // namespace depth::model
