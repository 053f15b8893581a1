#include "model/depth_anything_v2/dpt_head.h"

#include <array>
#include <stdexcept>

#include <torch/nn/functional/activation.h>
#include <torch/nn/functional/upsampling.h>
#include <torch/nn/modules/activation.h>
#include <torch/nn/modules/linear.h>

#include "model/depth_anything_v2/row_products.h"

namespace depth::model {

namespace F = torch::nn::functional;

namespace {

constexpr int64_t kPatchSize = 14;
constexpr int64_t kHeadHiddenChannels = 32;

torch::nn::Conv2d Conv3x3(int64_t in, int64_t out, bool bias = true) {
  return torch::nn::Conv2d(torch::nn::Conv2dOptions(in, out, 3).padding(1).bias(bias));
}

torch::nn::Conv2d Conv1x1(int64_t in, int64_t out) {
  return torch::nn::Conv2d(torch::nn::Conv2dOptions(in, out, 1));
}

torch::Tensor ResizeBilinear(const torch::Tensor& x, std::vector<int64_t> size,
                             bool align_corners) {
  return F::interpolate(x, F::InterpolateFuncOptions()
                               .size(std::move(size))
                               .mode(torch::kBilinear)
                               .align_corners(align_corners));
}

// A transposed convolution whose stride equals its kernel and has no padding
// writes each input pixel's own s x s output block: one matrix product of the
// pixels' channels with the weight as (s * s * out) x in, then a shuffle of
// the blocks into place. LibTorch 1.13 runs fp32 transposed convolutions
// without oneDNN, about 30x slower than this on the head's two. Channels-last
// output.
torch::Tensor BlockTransposedConv(const torch::Tensor& x, const torch::nn::ConvTranspose2dImpl& conv) {
  const int64_t batch = x.size(0), in = x.size(1), h = x.size(2), w = x.size(3);
  const int64_t s = conv.options.stride()->at(0);
  const int64_t out = conv.weight.size(1);
  // weight: in x out x s x s -> rows ordered (i, j, o), o fastest.
  const torch::Tensor matrix = conv.weight.permute({2, 3, 1, 0}).reshape({s * s * out, in});
  const torch::Tensor rows = x.permute({0, 2, 3, 1}).reshape({batch * h * w, in});
  const torch::Tensor blocks =
      RowsTimesTransposed(rows, matrix, conv.bias.defined() ? conv.bias.repeat({s * s}) : conv.bias);
  return blocks.view({batch, h, w, s, s, out})
      .permute({0, 1, 3, 2, 4, 5})
      .reshape({batch, h * s, w * s, out})
      .permute({0, 3, 1, 2});
}

bool IsBlockTransposedConv(const torch::nn::ConvTranspose2dImpl& conv) {
  const auto& o = conv.options;
  const std::array<int64_t, 2> zero{0, 0}, one{1, 1};
  const auto* padding = c10::get_if<torch::ExpandingArray<2>>(&o.padding());
  return *o.kernel_size() == *o.stride() && padding != nullptr && **padding == zero &&
         *o.output_padding() == zero && *o.dilation() == one && o.groups() == 1;
}

}  // namespace

ResidualConvUnitImpl::ResidualConvUnitImpl(int64_t features)
    : conv1(register_module("conv1", Conv3x3(features, features))),
      conv2(register_module("conv2", Conv3x3(features, features))) {}

torch::Tensor ResidualConvUnitImpl::forward(const torch::Tensor& x) {
  // In place on the convolutions' fresh outputs (x itself is still needed).
  return conv2->forward(conv1->forward(F::relu(x)).relu_()).add_(x);
}

FeatureFusionBlockImpl::FeatureFusionBlockImpl(int64_t features)
    : out_conv(register_module("out_conv", Conv1x1(features, features))),
      resConfUnit1(register_module("resConfUnit1", ResidualConvUnit(features))),
      resConfUnit2(register_module("resConfUnit2", ResidualConvUnit(features))) {}

torch::Tensor FeatureFusionBlockImpl::forward(const torch::Tensor& path,
                                              const torch::Tensor& skip,
                                              std::vector<int64_t> output_size) {
  torch::Tensor fused = skip.defined() ? path + resConfUnit1->forward(skip) : path;
  fused = resConfUnit2->forward(fused);
  return out_conv->forward(
      ResizeBilinear(fused, std::move(output_size), /*align_corners=*/true));
}

DptScratchImpl::DptScratchImpl(const DptHeadConfig& config)
    : layer1_rn(register_module(
          "layer1_rn", Conv3x3(config.out_channels[0], config.features, false))),
      layer2_rn(register_module(
          "layer2_rn", Conv3x3(config.out_channels[1], config.features, false))),
      layer3_rn(register_module(
          "layer3_rn", Conv3x3(config.out_channels[2], config.features, false))),
      layer4_rn(register_module(
          "layer4_rn", Conv3x3(config.out_channels[3], config.features, false))),
      refinenet1(register_module("refinenet1", FeatureFusionBlock(config.features))),
      refinenet2(register_module("refinenet2", FeatureFusionBlock(config.features))),
      refinenet3(register_module("refinenet3", FeatureFusionBlock(config.features))),
      refinenet4(register_module("refinenet4", FeatureFusionBlock(config.features))),
      output_conv1(register_module(
          "output_conv1", Conv3x3(config.features, config.features / 2))),
      output_conv2(register_module(
          "output_conv2",
          // In-place ReLUs: the full-resolution maps are the largest of the head.
          torch::nn::Sequential(Conv3x3(config.features / 2, kHeadHiddenChannels),
                                torch::nn::ReLU(torch::nn::ReLUOptions().inplace(true)),
                                Conv1x1(kHeadHiddenChannels, 1),
                                torch::nn::ReLU(torch::nn::ReLUOptions().inplace(true))))) {}

DPTHeadImpl::DPTHeadImpl(const DptHeadConfig& config)
    : projects(register_module("projects", torch::nn::ModuleList())),
      resize_layers(register_module("resize_layers", torch::nn::ModuleList())),
      scratch(register_module("scratch", DptScratch(config))) {
  for (const int64_t channels : config.out_channels) {
    projects->push_back(Conv1x1(config.in_channels, channels));
  }
  const auto& out = config.out_channels;
  // Token maps at the patch stride go to x4, x2, x1 and x0.5 resolution.
  resize_ = {
      torch::nn::AnyModule(torch::nn::ConvTranspose2d(
          torch::nn::ConvTranspose2dOptions(out[0], out[0], 4).stride(4))),
      torch::nn::AnyModule(torch::nn::ConvTranspose2d(
          torch::nn::ConvTranspose2dOptions(out[1], out[1], 2).stride(2))),
      torch::nn::AnyModule(torch::nn::Identity()),
      torch::nn::AnyModule(torch::nn::Conv2d(
          torch::nn::Conv2dOptions(out[3], out[3], 3).stride(2).padding(1))),
  };
  for (const auto& layer : resize_) resize_layers->push_back(layer.ptr());
}

torch::Tensor DPTHeadImpl::forward(const std::vector<torch::Tensor>& tokens,
                                   int64_t grid_h, int64_t grid_w,
                                   bool output_align_corners) {
  if (tokens.size() != resize_.size()) {
    throw std::invalid_argument("DPT head expects 4 token maps, got " +
                                std::to_string(tokens.size()));
  }
  // Channels-last throughout: a token sequence already is a channels-last
  // map, and oneDNN's convolutions run 1.7x (fp32) to 2.3x (bf16) faster on
  // it here than on NCHW, which they reorder on every call.
  std::vector<torch::Tensor> levels;
  for (size_t i = 0; i < tokens.size(); ++i) {
    const torch::Tensor& t = tokens[i];
    const torch::Tensor grid = t.reshape({t.size(0), grid_h, grid_w, t.size(2)})
                                   .permute({0, 3, 1, 2})
                                   .contiguous(torch::MemoryFormat::ChannelsLast);
    const torch::Tensor projected = projects[i]->as<torch::nn::Conv2d>()->forward(grid);
    const auto* transposed = resize_[i].ptr()->as<torch::nn::ConvTranspose2d>();
    levels.push_back(transposed != nullptr && IsBlockTransposedConv(*transposed)
                         ? BlockTransposedConv(projected, *transposed)
                         : resize_[i].forward(projected));
  }
  const torch::Tensor layer_1 = scratch->layer1_rn->forward(levels[0]);
  const torch::Tensor layer_2 = scratch->layer2_rn->forward(levels[1]);
  const torch::Tensor layer_3 = scratch->layer3_rn->forward(levels[2]);
  const torch::Tensor layer_4 = scratch->layer4_rn->forward(levels[3]);
  const auto size_of = [](const torch::Tensor& x) {
    return std::vector<int64_t>{x.size(2), x.size(3)};
  };

  torch::Tensor path = scratch->refinenet4->forward(layer_4, {}, size_of(layer_3));
  path = scratch->refinenet3->forward(path, layer_3, size_of(layer_2));
  path = scratch->refinenet2->forward(path, layer_2, size_of(layer_1));
  path = scratch->refinenet1->forward(path, layer_1,
                                      {2 * layer_1.size(2), 2 * layer_1.size(3)});

  const torch::Tensor hidden =
      ResizeBilinear(scratch->output_conv1->forward(path),
                     {kPatchSize * grid_h, kPatchSize * grid_w}, output_align_corners);
  return scratch->output_conv2->forward(hidden);
}

}  // namespace depth::model
