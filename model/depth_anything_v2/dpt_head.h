// The DPT decoder of Depth Anything v2: four ViT token maps are projected,
// brought to strides 4 / 8 / 16 / 32 of the patch grid, fused coarse to fine
// and turned into one non-negative map at the input resolution. Submodule
// names are the official ones ("scratch", "refinenet<k>", "resConfUnit<k>").
#ifndef DEPTH_MODEL_DEPTH_ANYTHING_V2_DPT_HEAD_H_
#define DEPTH_MODEL_DEPTH_ANYTHING_V2_DPT_HEAD_H_

#include <array>
#include <cstdint>
#include <vector>

#include <torch/nn/module.h>
#include <torch/nn/modules/container/any.h>
#include <torch/nn/modules/container/modulelist.h>
#include <torch/nn/modules/container/sequential.h>
#include <torch/nn/modules/conv.h>
#include <torch/nn/pimpl.h>
#include <torch/types.h>

namespace depth::model {

struct DptHeadConfig {
  int64_t in_channels = 384;  // ViT embedding size
  int64_t features = 64;      // channels of the fusion path
  std::array<int64_t, 4> out_channels = {48, 96, 192, 384};  // per token map
};

// x + conv2(relu(conv1(relu(x)))), 3x3 convolutions.
class ResidualConvUnitImpl : public torch::nn::Module {
 public:
  explicit ResidualConvUnitImpl(int64_t features);
  torch::Tensor forward(const torch::Tensor& x);

  torch::nn::Conv2d conv1{nullptr};
  torch::nn::Conv2d conv2{nullptr};
};
TORCH_MODULE(ResidualConvUnit);

// Adds the refined skip map (if defined) to the coarser path, refines again,
// upsamples (bilinear, align_corners=true) to output_size and mixes channels.
class FeatureFusionBlockImpl : public torch::nn::Module {
 public:
  explicit FeatureFusionBlockImpl(int64_t features);
  torch::Tensor forward(const torch::Tensor& path, const torch::Tensor& skip,
                        std::vector<int64_t> output_size);

  torch::nn::Conv2d out_conv{nullptr};
  ResidualConvUnit resConfUnit1{nullptr};
  ResidualConvUnit resConfUnit2{nullptr};
};
TORCH_MODULE(FeatureFusionBlock);

// The official code's "scratch" container: per-level 3x3 convolutions to the
// common width, the fusion blocks and the output convolutions.
class DptScratchImpl : public torch::nn::Module {
 public:
  explicit DptScratchImpl(const DptHeadConfig& config);

  torch::nn::Conv2d layer1_rn{nullptr};
  torch::nn::Conv2d layer2_rn{nullptr};
  torch::nn::Conv2d layer3_rn{nullptr};
  torch::nn::Conv2d layer4_rn{nullptr};
  FeatureFusionBlock refinenet1{nullptr};
  FeatureFusionBlock refinenet2{nullptr};
  FeatureFusionBlock refinenet3{nullptr};
  FeatureFusionBlock refinenet4{nullptr};
  torch::nn::Conv2d output_conv1{nullptr};
  torch::nn::Sequential output_conv2{nullptr};
};
TORCH_MODULE(DptScratch);

class DPTHeadImpl : public torch::nn::Module {
 public:
  explicit DPTHeadImpl(const DptHeadConfig& config);

  // tokens: four B x (grid_h * grid_w) x in_channels maps (class token
  // removed). Returns B x 1 x (14 grid_h) x (14 grid_w), before the final ReLU
  // of the model. The last upsampling (to 14 x the grid) is bilinear with
  // `output_align_corners`: false in Stereo Anywhere's copy, true upstream.
  torch::Tensor forward(const std::vector<torch::Tensor>& tokens, int64_t grid_h,
                        int64_t grid_w, bool output_align_corners = false);

  torch::nn::ModuleList projects{nullptr};
  // Registered through a ModuleList for the state-dict names; called through
  // AnyModule because the layers have different types.
  torch::nn::ModuleList resize_layers{nullptr};
  DptScratch scratch{nullptr};

 private:
  std::vector<torch::nn::AnyModule> resize_;
};
TORCH_MODULE(DPTHead);

}  // namespace depth::model

#endif  // DEPTH_MODEL_DEPTH_ANYTHING_V2_DPT_HEAD_H_
