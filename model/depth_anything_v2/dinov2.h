// The DINOv2 vision transformer backbone of Depth Anything v2: patch size 14,
// one class token, no register tokens, position embeddings learned for a
// 37 x 37 grid (518 x 518 pixels) and resampled to the input's grid.
#ifndef DEPTH_MODEL_DEPTH_ANYTHING_V2_DINOV2_H_
#define DEPTH_MODEL_DEPTH_ANYTHING_V2_DINOV2_H_

#include <cstdint>
#include <vector>

#include <torch/nn/module.h>
#include <torch/nn/modules/container/modulelist.h>
#include <torch/nn/modules/normalization.h>
#include <torch/nn/pimpl.h>
#include <torch/types.h>

#include "model/depth_anything_v2/dinov2_layers.h"

namespace depth::model {

struct DinoV2Config {
  int64_t embed_dim = 384;
  int64_t depth = 12;
  int64_t num_heads = 6;
};

class DinoVisionTransformerImpl : public torch::nn::Module {
 public:
  static constexpr int64_t kPatchSize = 14;
  // Side of the patch grid the position embeddings were trained on.
  static constexpr int64_t kPosEmbedGrid = 37;

  explicit DinoVisionTransformerImpl(const DinoV2Config& config);

  // Token sequences after the given blocks (0-based), each passed through the
  // final norm and stripped of its class token: B x (H/14 * W/14) x D.
  // x: B x 3 x H x W, normalised, H and W multiples of 14.
  std::vector<torch::Tensor> GetIntermediateLayers(
      const torch::Tensor& x, const std::vector<int64_t>& layers);

  // Position embeddings (class token first) for a grid_h x grid_w patch grid.
  torch::Tensor InterpolatePosEncoding(int64_t grid_h, int64_t grid_w) const;

  PatchEmbed patch_embed{nullptr};
  torch::Tensor cls_token;
  torch::Tensor pos_embed;
  // Used only by DINOv2's masked training; registered so that official
  // checkpoints load without unexpected keys.
  torch::Tensor mask_token;
  torch::nn::ModuleList blocks{nullptr};
  torch::nn::LayerNorm norm{nullptr};
};
TORCH_MODULE(DinoVisionTransformer);

}  // namespace depth::model

#endif  // DEPTH_MODEL_DEPTH_ANYTHING_V2_DINOV2_H_
