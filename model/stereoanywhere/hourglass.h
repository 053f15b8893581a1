// 3D hourglass that aggregates the masked mono correlation volume, with the
// two-view excitation: each scale of the volume is gated by sigmoids of shallow
// features of the left map (along left pixels) and of the right map (along
// right pixels).
//
// Volumes are B x C x H x W_left x W_right outside; inside, as in the official
// code, the convolutions run on B x C x W_right x H x W_left, the layout the
// checkpoint's 3D kernels were trained on.
#ifndef DEPTH_MODEL_STEREOANYWHERE_HOURGLASS_H_
#define DEPTH_MODEL_STEREOANYWHERE_HOURGLASS_H_

#include <cstdint>
#include <vector>

#include <torch/nn/module.h>
#include <torch/nn/modules/container/modulelist.h>
#include <torch/nn/modules/container/sequential.h>
#include <torch/nn/modules/conv.h>
#include <torch/nn/pimpl.h>
#include <torch/types.h>

namespace depth::model {

// Bias-free 3D convolution (cubic kernel). On CPU it calls oneDNN directly:
// LibTorch's heuristic sends batch-1 volumes with few channels to its
// unblocked slow_conv3d, about 20x slower. A pointwise kernel (1 x 1 x 1,
// stride 1, no padding) on a CPU fp32 volume is a matrix product over the
// voxels instead; the result is contiguous.
torch::Tensor Conv3d(const torch::Tensor& x, const torch::Tensor& weight,
                     int64_t stride, int64_t padding);

// Bias-free convolution (2D or 3D), instance norm, leaky relu.
class BasicConvImpl : public torch::nn::Module {
 public:
  BasicConvImpl(int64_t in_channels, int64_t out_channels, bool is_3d,
                int64_t kernel_size, int64_t stride, int64_t padding);

  torch::Tensor forward(const torch::Tensor& x);
  // forward of the channel concatenation of `parts`, without materialising
  // it: the convolution is linear, so each part meets its slice of the kernel.
  torch::Tensor ForwardConcatenated(const std::vector<torch::Tensor>& parts);

 private:
  torch::Tensor NormAndActivate(const torch::Tensor& y) const;

  int64_t stride_, padding_;
  torch::nn::Conv2d conv2d_{nullptr};
  torch::nn::Conv3d conv3d_{nullptr};
};
TORCH_MODULE(BasicConv);

// Gates a volume (B x C x W_right x H x W_left) by the excitation of both views.
class DoubleFeatureAttImpl : public torch::nn::Module {
 public:
  DoubleFeatureAttImpl(int64_t volume_channels, int64_t feature_channels,
                       int64_t kernel_size, int64_t stride, int64_t padding);

  torch::Tensor forward(const torch::Tensor& volume,
                        const torch::Tensor& features_left,
                        const torch::Tensor& features_right);

 private:
  torch::nn::Sequential feat_att_left_{nullptr};
  torch::nn::Sequential feat_att_right_{nullptr};
};
TORCH_MODULE(DoubleFeatureAtt);

class HourglassImpl : public torch::nn::Module {
 public:
  // feature_channels: channels of the excitation features per scale, from the
  // volume's resolution (1/4) down by 2 each (scales = its size).
  HourglassImpl(int64_t in_channels, int64_t out_channels,
                const std::vector<int64_t>& feature_channels);

  // volume: B x in_channels x H x W x W; features_*: one map per scale.
  // Returns B x out_channels x H x W x W.
  torch::Tensor forward(const torch::Tensor& volume,
                        const std::vector<torch::Tensor>& features_left,
                        const std::vector<torch::Tensor>& features_right);

 private:
  int64_t number_of_scales_;
  torch::nn::ModuleList down_layers_{nullptr};
  torch::nn::ModuleList agg_layers_{nullptr};
  torch::nn::Sequential final_agg_{nullptr};
  torch::nn::ModuleList feature_atts_{nullptr};
  torch::nn::ModuleList feature_atts_up_{nullptr};
  DoubleFeatureAtt final_feature_atts_up_{nullptr};
};
TORCH_MODULE(Hourglass);

}  // namespace depth::model

#endif  // DEPTH_MODEL_STEREOANYWHERE_HOURGLASS_H_
