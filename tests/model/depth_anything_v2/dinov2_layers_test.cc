#include "model/depth_anything_v2/dinov2_layers.h"

#include <cmath>

#include <gtest/gtest.h>
#include <torch/torch.h>

namespace depth::model {
namespace {

// Softmax attention written out on whole tensors, as the reference does.
torch::Tensor NaiveAttention(AttentionImpl& attention, const torch::Tensor& x,
                             int64_t num_heads) {
  const int64_t batch = x.size(0);
  const int64_t tokens = x.size(1);
  const int64_t dim = x.size(2);
  const torch::Tensor qkv = attention.qkv->forward(x)
                                .reshape({batch, tokens, 3, num_heads, dim / num_heads})
                                .permute({2, 0, 3, 1, 4});
  const double scale = 1.0 / std::sqrt(static_cast<double>(dim / num_heads));
  const torch::Tensor weights =
      torch::matmul(qkv[0] * scale, qkv[1].transpose(-2, -1)).softmax(-1);
  return attention.proj->forward(
      torch::matmul(weights, qkv[2]).transpose(1, 2).reshape({batch, tokens, dim}));
}

// Enough tokens for the logits to be split into several query blocks, the
// last one short.
TEST(AttentionTest, BlockwiseMatchesWholeTensorAttention) {
  torch::manual_seed(0);
  constexpr int64_t kHeads = 2;
  Attention attention(32, kHeads);
  const torch::Tensor x = torch::randn({2, 2500, 32});
  torch::NoGradGuard no_grad;
  const torch::Tensor expected = NaiveAttention(*attention, x, kHeads);
  const torch::Tensor actual = attention->forward(x);
  ASSERT_EQ(actual.sizes(), expected.sizes());
  EXPECT_LE((actual - expected).abs().max().item<float>(), 1e-5);
}

TEST(MlpTest, ExactGeluBetweenLayers) {
  torch::manual_seed(0);
  Mlp mlp(8, 32);
  const torch::Tensor x = torch::randn({3, 5, 8});
  torch::NoGradGuard no_grad;
  const torch::Tensor expected = mlp->fc2->forward(torch::gelu(mlp->fc1->forward(x)));
  EXPECT_TRUE(torch::allclose(mlp->forward(x), expected));
}

}  // namespace
}  // namespace depth::model
