#include "model/stereoanywhere/extractor.h"

#include <string>
#include <utility>

#include <torch/torch.h>

namespace depth::model {
namespace {

namespace nn = torch::nn;

nn::Conv2d MakeConv(int64_t in, int64_t out, int64_t kernel, int64_t stride = 1) {
  return nn::Conv2d(
      nn::Conv2dOptions(in, out, kernel).stride(stride).padding(kernel / 2));
}


// `x` is a fresh convolution output, normalised in place; a folded batch norm
// is already part of that convolution.
torch::Tensor ApplyNorm(torch::Tensor x, NormKind kind, nn::BatchNorm2d batch_norm,
                        bool folded) {
  if (kind == NormKind::kInstance) return InstanceNormInPlace(std::move(x));
  return folded ? x : batch_norm->forward(x);
}

nn::BatchNorm2d MaybeBatchNorm(NormKind kind, int64_t channels) {
  return kind == NormKind::kBatch ? nn::BatchNorm2d(channels)
                                  : nn::BatchNorm2d(nullptr);
}

}  // namespace

torch::Tensor InstanceNormInPlace(torch::Tensor x) {
  x.sub_(x.mean({2, 3}, /*keepdim=*/true));
  // fp16 ends at 65504: squares of values above 256 would overflow.
  const torch::Tensor centred = x.scalar_type() == torch::kHalf ? x.to(torch::kFloat) : x;
  const torch::Tensor var = centred.square().mean({2, 3}, /*keepdim=*/true);
  return x.mul_(torch::rsqrt(var + 1e-5));
}

void FoldBatchNormIntoConv(nn::Conv2dImpl& conv,
                           const nn::BatchNorm2dImpl& norm) {
  torch::NoGradGuard no_grad;
  const torch::Tensor scale =
      norm.weight / torch::sqrt(norm.running_var + norm.options.eps());
  conv.weight.mul_(scale.view({-1, 1, 1, 1}));
  conv.bias.copy_((conv.bias - norm.running_mean) * scale + norm.bias);
}

ResidualBlockImpl::ResidualBlockImpl(int64_t in_planes, int64_t planes,
                                     NormKind norm, int64_t stride)
    : norm_(norm) {
  conv1_ = register_module("conv1", MakeConv(in_planes, planes, 3, stride));
  conv2_ = register_module("conv2", MakeConv(planes, planes, 3));
  norm1_ = MaybeBatchNorm(norm, planes);
  norm2_ = MaybeBatchNorm(norm, planes);
  if (norm1_) {
    register_module("norm1", norm1_);
    register_module("norm2", norm2_);
  }
  if (stride != 1 || in_planes != planes) {
    downsample_conv_ = MakeConv(in_planes, planes, 1, stride);
    norm3_ = MaybeBatchNorm(norm, planes);
    nn::Sequential downsample(downsample_conv_);
    if (norm3_) {
      register_module("norm3", norm3_);
      downsample->push_back(norm3_);
    }
    register_module("downsample", downsample);
  }
}

torch::Tensor ResidualBlockImpl::Normalize(
    torch::Tensor x, const nn::BatchNorm2d& batch_norm) const {
  return ApplyNorm(std::move(x), norm_, batch_norm, norm_folded_);
}

torch::Tensor ResidualBlockImpl::forward(const torch::Tensor& x) {
  torch::Tensor y = Normalize(conv1_->forward(x), norm1_).relu_();
  y = Normalize(conv2_->forward(y), norm2_).relu_();
  const torch::Tensor shortcut =
      downsample_conv_ ? Normalize(downsample_conv_->forward(x), norm3_) : x;
  return y.add_(shortcut).relu_();
}

void ResidualBlockImpl::FoldBatchNorm() {
  if (norm_ != NormKind::kBatch || norm_folded_) return;
  FoldBatchNormIntoConv(*conv1_, *norm1_);
  FoldBatchNormIntoConv(*conv2_, *norm2_);
  if (downsample_conv_) FoldBatchNormIntoConv(*downsample_conv_, *norm3_);
  norm_folded_ = true;
}

ResidualEncoderImpl::ResidualEncoderImpl(NormKind norm, int64_t n_downsample)
    : norm_(norm) {
  norm1_ = MaybeBatchNorm(norm, 64);
  if (norm1_) register_module("norm1", norm1_);
  conv1_ = register_module("conv1",
                           MakeConv(3, 64, 7, n_downsample > 2 ? 2 : 1));
  layer1_ = MakeLayer("layer1", 64, 1);
  layer2_ = MakeLayer("layer2", 96, n_downsample > 1 ? 2 : 1);
  layer3_ = MakeLayer("layer3", 128, n_downsample > 0 ? 2 : 1);
}

nn::Sequential ResidualEncoderImpl::MakeLayer(const std::string& name,
                                              int64_t planes, int64_t stride) {
  nn::Sequential layer(ResidualBlock(in_planes_, planes, norm_, stride),
                       ResidualBlock(planes, planes, norm_, 1));
  in_planes_ = planes;
  return register_module(name, layer);
}

torch::Tensor ResidualEncoderImpl::Stem(const torch::Tensor& x) {
  // Channels-last maps: oneDNN runs these full-resolution convolutions about
  // twice as fast as in NCHW.
  torch::Tensor y =
      ApplyNorm(conv1_->forward(x.contiguous(torch::MemoryFormat::ChannelsLast)),
                norm_, norm1_, norm_folded_)
          .relu_();
  y = layer1_->forward(y);
  y = layer2_->forward(y);
  return layer3_->forward(y);
}

void ResidualEncoderImpl::FoldBatchNorm() {
  if (norm_ != NormKind::kBatch || norm_folded_) return;
  FoldBatchNormIntoConv(*conv1_, *norm1_);
  norm_folded_ = true;
  for (const auto& module : modules(/*include_self=*/false)) {
    if (auto* block = module->as<ResidualBlockImpl>()) block->FoldBatchNorm();
  }
}

BasicEncoderImpl::BasicEncoderImpl(int64_t output_dim, NormKind norm,
                                   int64_t n_downsample)
    : ResidualEncoderImpl(norm, n_downsample) {
  conv2_ = register_module("conv2", MakeConv(128, output_dim, 1));
}

torch::Tensor BasicEncoderImpl::forward(const torch::Tensor& x) {
  return conv2_->forward(Stem(x));
}

MultiBasicEncoderImpl::MultiBasicEncoderImpl(int64_t hidden_dim, NormKind norm,
                                             int64_t n_downsample)
    : ResidualEncoderImpl(norm, n_downsample) {
  layer4_ = MakeLayer("layer4", 128, 2);
  layer5_ = MakeLayer("layer5", 128, 2);
  outputs08_ = MakeHeads("outputs08", hidden_dim, true);
  outputs16_ = MakeHeads("outputs16", hidden_dim, true);
  outputs32_ = MakeHeads("outputs32", hidden_dim, false);
}

nn::ModuleList MultiBasicEncoderImpl::MakeHeads(const std::string& name,
                                                int64_t dim,
                                                bool with_residual_block) {
  nn::ModuleList heads;
  for (int head = 0; head < 2; ++head) {
    if (with_residual_block) {
      heads->push_back(nn::Sequential(ResidualBlock(128, 128, norm_, 1),
                                      MakeConv(128, dim, 3)));
    } else {
      heads->push_back(MakeConv(128, dim, 3));
    }
  }
  return register_module(name, heads);
}

ContextFeatures MultiBasicEncoderImpl::forward(const torch::Tensor& x) {
  ContextFeatures features;
  const auto run_heads = [&features](const nn::ModuleList& heads,
                                     const torch::Tensor& input) {
    std::vector<torch::Tensor> outputs;
    for (const auto& head : *heads) {
      if (auto* sequential = head->as<nn::SequentialImpl>()) {
        outputs.push_back(sequential->forward(input));
      } else {
        outputs.push_back(head->as<nn::Conv2dImpl>()->forward(input));
      }
    }
    features.hidden.push_back(outputs[0]);
    features.context.push_back(outputs[1]);
  };
  const torch::Tensor level0 = Stem(x);
  run_heads(outputs08_, level0);
  const torch::Tensor level1 = layer4_->forward(level0);
  run_heads(outputs16_, level1);
  run_heads(outputs32_, layer5_->forward(level1));
  return features;
}

}  // namespace depth::model
