// Building blocks of the DINOv2 vision transformer (pre-norm blocks with
// layer scale). Submodule and parameter names are the official ones, so an
// official state dict loads without renaming.
#ifndef DEPTH_MODEL_DEPTH_ANYTHING_V2_DINOV2_LAYERS_H_
#define DEPTH_MODEL_DEPTH_ANYTHING_V2_DINOV2_LAYERS_H_

#include <cstdint>

#include <torch/nn/module.h>
#include <torch/nn/modules/conv.h>
#include <torch/nn/modules/linear.h>
#include <torch/nn/modules/normalization.h>
#include <torch/nn/pimpl.h>
#include <torch/types.h>

namespace depth::model {

// Non-overlapping patches projected to tokens: B x 3 x H x W -> B x N x D,
// N = (H / patch) * (W / patch) in row-major patch order.
class PatchEmbedImpl : public torch::nn::Module {
 public:
  PatchEmbedImpl(int64_t patch_size, int64_t embed_dim);
  torch::Tensor forward(const torch::Tensor& x);

  torch::nn::Conv2d proj{nullptr};
};
TORCH_MODULE(PatchEmbed);

// Multi-head self-attention over B x N x D tokens.
class AttentionImpl : public torch::nn::Module {
 public:
  AttentionImpl(int64_t dim, int64_t num_heads);
  torch::Tensor forward(const torch::Tensor& x);

  torch::nn::Linear qkv{nullptr};
  torch::nn::Linear proj{nullptr};

 private:
  // Logits computed per block of query rows: about 4 MB in float per thread,
  // so a block stays in cache between its product, its softmax and its use.
  static constexpr int64_t kLogitsBlockElements = int64_t{1} << 20;

  int64_t num_heads_;
  double scale_;
};
TORCH_MODULE(Attention);

// Learned per-channel scaling of a residual branch.
class LayerScaleImpl : public torch::nn::Module {
 public:
  explicit LayerScaleImpl(int64_t dim);
  torch::Tensor forward(const torch::Tensor& x);

  torch::Tensor gamma;
};
TORCH_MODULE(LayerScale);

// Two linear layers with an exact (erf) GELU between them.
class MlpImpl : public torch::nn::Module {
 public:
  MlpImpl(int64_t dim, int64_t hidden_dim);
  torch::Tensor forward(const torch::Tensor& x);

  torch::nn::Linear fc1{nullptr};
  torch::nn::Linear fc2{nullptr};
};
TORCH_MODULE(Mlp);

// x + ls1(attn(norm1(x))), then + ls2(mlp(norm2(x))); MLP ratio 4.
class BlockImpl : public torch::nn::Module {
 public:
  BlockImpl(int64_t dim, int64_t num_heads);
  torch::Tensor forward(const torch::Tensor& x);
  // forward's two halves, apart for timing: x + ls1(attn(norm1(x))) and
  // x + ls2(mlp(norm2(x))).
  torch::Tensor AttentionResidual(const torch::Tensor& x);
  torch::Tensor MlpResidual(const torch::Tensor& x);

  torch::nn::LayerNorm norm1{nullptr};
  Attention attn{nullptr};
  LayerScale ls1{nullptr};
  torch::nn::LayerNorm norm2{nullptr};
  Mlp mlp{nullptr};
  LayerScale ls2{nullptr};
};
TORCH_MODULE(Block);

// DINOv2's LayerNorm (epsilon 1e-6 instead of PyTorch's 1e-5).
torch::nn::LayerNorm DinoLayerNorm(int64_t dim);

}  // namespace depth::model

#endif  // DEPTH_MODEL_DEPTH_ANYTHING_V2_DINOV2_LAYERS_H_
