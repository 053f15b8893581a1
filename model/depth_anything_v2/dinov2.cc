#include "model/depth_anything_v2/dinov2.h"

#include <algorithm>
#include <cmath>
#include <stdexcept>
#include <string>

#include <torch/nn/functional/upsampling.h>

namespace depth::model {

namespace F = torch::nn::functional;

DinoVisionTransformerImpl::DinoVisionTransformerImpl(const DinoV2Config& config)
    : patch_embed(register_module("patch_embed",
                                  PatchEmbed(kPatchSize, config.embed_dim))),
      cls_token(register_parameter("cls_token",
                                   torch::zeros({1, 1, config.embed_dim}))),
      pos_embed(register_parameter(
          "pos_embed",
          torch::zeros({1, kPosEmbedGrid * kPosEmbedGrid + 1, config.embed_dim}))),
      mask_token(register_parameter("mask_token",
                                    torch::zeros({1, config.embed_dim}))),
      blocks(register_module("blocks", torch::nn::ModuleList())),
      norm(register_module("norm", DinoLayerNorm(config.embed_dim))) {
  for (int64_t i = 0; i < config.depth; ++i) {
    blocks->push_back(Block(config.embed_dim, config.num_heads));
  }
}

torch::Tensor DinoVisionTransformerImpl::InterpolatePosEncoding(
    int64_t grid_h, int64_t grid_w) const {
  // The official code keeps the table as is only for the square training grid.
  if (grid_h == kPosEmbedGrid && grid_w == kPosEmbedGrid) return pos_embed;
  const int64_t dim = pos_embed.size(2);
  const torch::Tensor class_pos = pos_embed.slice(1, 0, 1);
  const torch::Tensor patch_grid =
      pos_embed.slice(1, 1)
          .reshape({1, kPosEmbedGrid, kPosEmbedGrid, dim})
          .permute({0, 3, 1, 2});
  // DINOv2 asks for a scale factor of (grid + 0.1) / 37, a guard against
  // floor() losing a row; the kernel then samples with that factor rather than
  // with grid / 37, which moves every embedding slightly. Reproduced exactly.
  const double side = std::sqrt(static_cast<double>(kPosEmbedGrid * kPosEmbedGrid));
  const std::vector<double> scale = {(grid_h + 0.1) / side, (grid_w + 0.1) / side};
  const torch::Tensor resized = F::interpolate(
      patch_grid, F::InterpolateFuncOptions()
                      .scale_factor(scale)
                      .mode(torch::kBicubic)
                      .align_corners(false)
                      .recompute_scale_factor(false));
  if (resized.size(2) != grid_h || resized.size(3) != grid_w) {
    throw std::logic_error("position embedding resampled to " +
                           std::to_string(resized.size(2)) + "x" +
                           std::to_string(resized.size(3)) + " instead of " +
                           std::to_string(grid_h) + "x" + std::to_string(grid_w));
  }
  return torch::cat({class_pos, resized.permute({0, 2, 3, 1}).reshape({1, -1, dim})}, 1);
}

std::vector<torch::Tensor> DinoVisionTransformerImpl::GetIntermediateLayers(
    const torch::Tensor& x, const std::vector<int64_t>& layers) {
  if (x.dim() != 4 || x.size(1) != 3 || x.size(2) % kPatchSize != 0 ||
      x.size(3) % kPatchSize != 0) {
    throw std::invalid_argument(
        "DINOv2 expects B x 3 x H x W with H and W multiples of 14, got " +
        c10::str(x.sizes()));
  }
  const int64_t grid_h = x.size(2) / kPatchSize;
  const int64_t grid_w = x.size(3) / kPatchSize;
  torch::Tensor tokens = patch_embed->forward(x);
  tokens = torch::cat({cls_token.expand({tokens.size(0), -1, -1}), tokens}, 1);
  tokens = tokens + InterpolatePosEncoding(grid_h, grid_w);

  std::vector<torch::Tensor> outputs;
  const int64_t last = *std::max_element(layers.begin(), layers.end());
  for (int64_t i = 0; i <= last; ++i) {
    tokens = blocks->at<BlockImpl>(i).forward(tokens);
    if (std::find(layers.begin(), layers.end(), i) != layers.end()) {
      outputs.push_back(norm->forward(tokens).slice(1, 1));
    }
  }
  return outputs;
}

}  // namespace depth::model
