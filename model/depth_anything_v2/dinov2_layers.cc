#include "model/depth_anything_v2/dinov2_layers.h"

#include <algorithm>
#include <cmath>
#include <vector>

#include <torch/nn/functional/activation.h>

#include "model/depth_anything_v2/row_products.h"
#include "model/depth_anything_v2/softmax_rows.h"
#include "model/parallel_chunks.h"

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
  const int64_t head_dim = dim / num_heads_;
  // B x N x {q, k, v} x heads x head_dim; k and v stay views of it.
  const torch::Tensor qkv_heads =
      LinearOnRows(x, qkv->weight, qkv->bias).view({batch, tokens, 3, num_heads_, head_dim});
  // Scaling q before the product (not the logits after) matches the
  // reference's rounding.
  const torch::Tensor q = qkv_heads.select(2, 0) * scale_;
  const torch::Tensor k = qkv_heads.select(2, 1);
  const torch::Tensor v = qkv_heads.select(2, 2);
  // One head and a block of query rows at a time: the whole
  // B x heads x N x N logits tensor (360 MB at 518 x 1036) is slow to
  // allocate, fill and normalise, far out of cache. Heads are written straight
  // into their columns of the B x N x D result.
  const int64_t block_rows = std::clamp<int64_t>(kLogitsBlockElements / tokens, 1, tokens);
  // In the dtype of the projections, which autocast may have lowered.
  torch::Tensor mixed = torch::empty({batch, tokens, dim}, q.options());
  const auto run_heads = [&](int64_t begin, int64_t end) {
    const torch::Tensor logits = torch::empty({block_rows, tokens}, q.options());
    for (int64_t pair = begin; pair < end; ++pair) {
      const int64_t b = pair / num_heads_, h = pair % num_heads_;
      // logits = q k^T and out = p v = p (v^T)^T: both "rows times transposed".
      // Each head's q dense too: for rows strided between heads oneDNN's bf16
      // matmul takes its slower gemm kernel (0.44 against 0.38 ms a block).
      const torch::Tensor head_q = q[b].select(1, h).contiguous();
      const torch::Tensor head_k = k[b].select(1, h).contiguous();
      const torch::Tensor head_v_t = v[b].select(1, h).t().contiguous();
      const torch::Tensor head_out = mixed[b].slice(1, h * head_dim, (h + 1) * head_dim);
      for (int64_t start = 0; start < tokens; start += block_rows) {
        const int64_t stop = std::min(start + block_rows, tokens);
        torch::Tensor block =
            RowsTimesTransposed(head_q.slice(0, start, stop), head_k, {}, logits);
        SoftmaxRowsInPlace(block);
        head_out.slice(0, start, stop).copy_(RowsTimesTransposed(block, head_v_t));
      }
    }
  };
  if (!x.device().is_cpu()) {
    run_heads(0, batch * num_heads_);  // on the caller's stream
  } else {
    // On the CPU the (image, head) pairs are spread over the threads, each
    // running whole heads single-threaded in a logits buffer of its own: one
    // parallel region per block, not three per block of rows. The arithmetic
    // of each head is unchanged.
    ParallelChunks(batch * num_heads_, run_heads);
  }
  return LinearOnRows(mixed, proj->weight, proj->bias);
}

LayerScaleImpl::LayerScaleImpl(int64_t dim)
    : gamma(register_parameter("gamma", torch::ones({dim}))) {}

torch::Tensor LayerScaleImpl::forward(const torch::Tensor& x) { return x * gamma; }

MlpImpl::MlpImpl(int64_t dim, int64_t hidden_dim)
    : fc1(register_module("fc1", torch::nn::Linear(dim, hidden_dim))),
      fc2(register_module("fc2", torch::nn::Linear(hidden_dim, dim))) {}

torch::Tensor MlpImpl::forward(const torch::Tensor& x) {
  torch::Tensor hidden = LinearOnRows(x, fc1->weight, fc1->bias);
  // In place: the hidden activations are the largest tensor of a block.
  torch::gelu_(hidden);
  return LinearOnRows(hidden, fc2->weight, fc2->bias);
}

BlockImpl::BlockImpl(int64_t dim, int64_t num_heads)
    : norm1(register_module("norm1", DinoLayerNorm(dim))),
      attn(register_module("attn", Attention(dim, num_heads))),
      ls1(register_module("ls1", LayerScale(dim))),
      norm2(register_module("norm2", DinoLayerNorm(dim))),
      mlp(register_module("mlp", Mlp(dim, 4 * dim))),
      ls2(register_module("ls2", LayerScale(dim))) {}

// Layer scale and residual sum in one pass each: x + branch * gamma.
torch::Tensor BlockImpl::AttentionResidual(const torch::Tensor& x) {
  return x.addcmul(attn->forward(norm1->forward(x)), ls1->gamma);
}

torch::Tensor BlockImpl::MlpResidual(const torch::Tensor& x) {
  return x.addcmul(mlp->forward(norm2->forward(x)), ls2->gamma);
}

torch::Tensor BlockImpl::forward(const torch::Tensor& x) {
  // In place on the first sum's fresh result (the caller may still hold x).
  torch::Tensor y = AttentionResidual(x);
  return y.addcmul_(mlp->forward(norm2->forward(y)), ls2->gamma);
}

}  // namespace depth::model
