#include "model/depth_anything_v2/dinov2_layers.h"

#include <cmath>
#include <vector>

#include <torch/nn/functional/activation.h>

namespace depth::model {

namespace F = torch::nn::functional;

torch::nn::LayerNorm DinoLayerNorm(int64_t dim) {
  return torch::nn::LayerNorm(
      torch::nn::LayerNormOptions(std::vector<int64_t>{dim}).eps(1e-6));
}

PatchEmbedImpl::PatchEmbedImpl(int64_t patch_size, int64_t embed_dim)
    : proj(register_module(
          "proj", torch::nn::Conv2d(torch::nn::Conv2dOptions(3, embed_dim, patch_size)
                                        .stride(patch_size)))) {}

torch::Tensor PatchEmbedImpl::forward(const torch::Tensor& x) {
  return proj->forward(x).flatten(2).transpose(1, 2);
}

AttentionImpl::AttentionImpl(int64_t dim, int64_t num_heads)
    : qkv(register_module("qkv", torch::nn::Linear(dim, 3 * dim))),
      proj(register_module("proj", torch::nn::Linear(dim, dim))),
      num_heads_(num_heads),
      scale_(1.0 / std::sqrt(static_cast<double>(dim / num_heads))) {}

torch::Tensor AttentionImpl::forward(const torch::Tensor& x) {
  const int64_t batch = x.size(0);
  const int64_t tokens = x.size(1);
  const int64_t dim = x.size(2);
  // 3 x B x heads x N x head_dim.
  const torch::Tensor qkv_heads =
      qkv->forward(x)
          .reshape({batch, tokens, 3, num_heads_, dim / num_heads_})
          .permute({2, 0, 3, 1, 4});
  // Scaling q before the product (not the logits after) matches the
  // reference's rounding.
  const torch::Tensor logits =
      torch::matmul(qkv_heads[0] * scale_, qkv_heads[1].transpose(-2, -1));
  const torch::Tensor mixed = torch::matmul(logits.softmax(-1), qkv_heads[2]);
  return proj->forward(mixed.transpose(1, 2).reshape({batch, tokens, dim}));
}

LayerScaleImpl::LayerScaleImpl(int64_t dim)
    : gamma(register_parameter("gamma", torch::ones({dim}))) {}

torch::Tensor LayerScaleImpl::forward(const torch::Tensor& x) { return x * gamma; }

MlpImpl::MlpImpl(int64_t dim, int64_t hidden_dim)
    : fc1(register_module("fc1", torch::nn::Linear(dim, hidden_dim))),
      fc2(register_module("fc2", torch::nn::Linear(hidden_dim, dim))) {}

torch::Tensor MlpImpl::forward(const torch::Tensor& x) {
  return fc2->forward(F::gelu(fc1->forward(x)));
}

BlockImpl::BlockImpl(int64_t dim, int64_t num_heads)
    : norm1(register_module("norm1", DinoLayerNorm(dim))),
      attn(register_module("attn", Attention(dim, num_heads))),
      ls1(register_module("ls1", LayerScale(dim))),
      norm2(register_module("norm2", DinoLayerNorm(dim))),
      mlp(register_module("mlp", Mlp(dim, 4 * dim))),
      ls2(register_module("ls2", LayerScale(dim))) {}

torch::Tensor BlockImpl::forward(torch::Tensor x) {
  x = x + ls1->forward(attn->forward(norm1->forward(x)));
  return x + ls2->forward(mlp->forward(norm2->forward(x)));
}

}  // namespace depth::model
