// Residual convolutional encoders of RAFT-Stereo as used by Stereo Anywhere: the
// feature encoder ("fnet", instance norm) over both images and the multi-level
// context encoder ("cnet", batch norm) over the left monocular map.
#ifndef DEPTH_MODEL_STEREOANYWHERE_EXTRACTOR_H_
#define DEPTH_MODEL_STEREOANYWHERE_EXTRACTOR_H_

#include <cstdint>
#include <string>
#include <vector>

#include <torch/nn/module.h>
#include <torch/nn/modules/batchnorm.h>
#include <torch/nn/modules/container/modulelist.h>
#include <torch/nn/modules/container/sequential.h>
#include <torch/nn/modules/conv.h>
#include <torch/nn/pimpl.h>
#include <torch/types.h>

namespace depth::model {

enum class NormKind {
  kInstance,  // per-sample statistics, no parameters
  kBatch,     // eval-mode running statistics, foldable into the convolution
};

// Folds an eval-mode batch norm that follows `conv` (with bias) into its
// weight and bias.
// Instance norm (no parameters), in place and in the input's memory layout
// (at::instance_norm would copy channels-last maps to NCHW). Two passes (mean,
// then the mean square of the centred maps) are as exact as the reference's
// and, being plain vectorised reductions, several times faster than
// var_mean's Welford loop. The variance of fp16 maps is taken in fp32.
torch::Tensor InstanceNormInPlace(torch::Tensor x);

void FoldBatchNormIntoConv(torch::nn::Conv2dImpl& conv,
                           const torch::nn::BatchNorm2dImpl& norm);

// conv-norm-relu twice plus a (strided 1x1 conv + norm) shortcut when the
// shape changes.
class ResidualBlockImpl : public torch::nn::Module {
 public:
  ResidualBlockImpl(int64_t in_planes, int64_t planes, NormKind norm,
                    int64_t stride);

  torch::Tensor forward(const torch::Tensor& x);

  // After loading: batch norms become part of the convolutions.
  void FoldBatchNorm();

 private:
  // Normalises `x`, a fresh convolution output, in place.
  torch::Tensor Normalize(torch::Tensor x, const torch::nn::BatchNorm2d& batch_norm) const;

  NormKind norm_;
  bool norm_folded_ = false;
  torch::nn::Conv2d conv1_{nullptr};
  torch::nn::Conv2d conv2_{nullptr};
  torch::nn::BatchNorm2d norm1_{nullptr};
  torch::nn::BatchNorm2d norm2_{nullptr};
  // Shortcut: "downsample" = [conv, norm3] (the same norm3 module twice in the
  // state dict, as in the official code).
  torch::nn::Conv2d downsample_conv_{nullptr};
  torch::nn::BatchNorm2d norm3_{nullptr};
};
TORCH_MODULE(ResidualBlock);

// The full-resolution stem shared by both encoders: 7x7 conv, norm, relu and
// three stages of two residual blocks (64, 96, 128 channels).
class ResidualEncoderImpl : public torch::nn::Module {
 public:
  // See FoldBatchNorm of ResidualBlockImpl; covers every block below too.
  void FoldBatchNorm();

 protected:
  ResidualEncoderImpl(NormKind norm, int64_t n_downsample);

  torch::Tensor Stem(const torch::Tensor& x);
  // Two residual blocks, the first with `stride`, registered as `name`.
  torch::nn::Sequential MakeLayer(const std::string& name, int64_t planes,
                                  int64_t stride);

  NormKind norm_;

 private:
  int64_t in_planes_ = 64;
  bool norm_folded_ = false;
  torch::nn::Conv2d conv1_{nullptr};
  torch::nn::BatchNorm2d norm1_{nullptr};
  torch::nn::Sequential layer1_{nullptr};
  torch::nn::Sequential layer2_{nullptr};
  torch::nn::Sequential layer3_{nullptr};
};

// "fnet": images in [-1, 1] -> output_dim channels at 1 / 2^n_downsample.
class BasicEncoderImpl : public ResidualEncoderImpl {
 public:
  BasicEncoderImpl(int64_t output_dim, NormKind norm, int64_t n_downsample);

  torch::Tensor forward(const torch::Tensor& x);

 private:
  torch::nn::Conv2d conv2_{nullptr};
};
TORCH_MODULE(BasicEncoder);

// Raw outputs of the context encoder per GRU level (0 = finest): the hidden
// state before tanh and the context input before relu.
struct ContextFeatures {
  std::vector<torch::Tensor> hidden;
  std::vector<torch::Tensor> context;
};

// "cnet": three GRU levels at 1 / 2^n_downsample, twice and four times coarser.
class MultiBasicEncoderImpl : public ResidualEncoderImpl {
 public:
  MultiBasicEncoderImpl(int64_t hidden_dim, NormKind norm,
                        int64_t n_downsample);

  ContextFeatures forward(const torch::Tensor& x);

 private:
  // Two heads (hidden, context) per level; levels 0 and 1 put a residual block
  // before the output convolution.
  torch::nn::ModuleList MakeHeads(const std::string& name, int64_t dim,
                                  bool with_residual_block);

  torch::nn::Sequential layer4_{nullptr};
  torch::nn::Sequential layer5_{nullptr};
  torch::nn::ModuleList outputs08_{nullptr};
  torch::nn::ModuleList outputs16_{nullptr};
  torch::nn::ModuleList outputs32_{nullptr};
};
TORCH_MODULE(MultiBasicEncoder);

}  // namespace depth::model

#endif  // DEPTH_MODEL_STEREOANYWHERE_EXTRACTOR_H_
