#include "model/stereoanywhere/extractor.h"

#include <gtest/gtest.h>
#include <torch/torch.h>

namespace depth::model {
namespace {

TEST(InstanceNormTest, NormalisesEachMapOfEachSample) {
  torch::manual_seed(5);
  const torch::Tensor x = torch::randn({2, 3, 6, 7}) * 4 + 9;
  const torch::Tensor expected = torch::instance_norm(x, {}, {}, {}, {}, /*use_input_stats=*/true, 0, 1e-5, false);
  EXPECT_TRUE(torch::allclose(InstanceNormInPlace(x.clone()), expected, 1e-5, 1e-5));
}

// fp16 squares overflow above 256: the variance must not.
TEST(InstanceNormTest, Fp16MapsOfLargeValuesStayFinite) {
  torch::manual_seed(6);
  const torch::Tensor x = torch::randn({1, 2, 8, 8}) * 1000;
  const torch::Tensor normalised = InstanceNormInPlace(x.to(torch::kHalf));
  ASSERT_EQ(normalised.scalar_type(), torch::kHalf);
  ASSERT_TRUE(torch::isfinite(normalised).all().item<bool>());
  const torch::Tensor expected = torch::instance_norm(x, {}, {}, {}, {}, /*use_input_stats=*/true, 0, 1e-5, false);
  EXPECT_TRUE(torch::allclose(normalised.to(torch::kFloat), expected, 1e-2, 1e-2));
}

}  // namespace
}  // namespace depth::model
