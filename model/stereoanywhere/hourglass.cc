#include "model/stereoanywhere/hourglass.h"

#include <algorithm>
#include <stdexcept>
#include <string>

#include <torch/torch.h>

namespace depth::model {
namespace {

namespace nn = torch::nn;
namespace F = torch::nn::functional;

// Trilinear (align_corners) resize of a 5D tensor to `like`'s spatial size.
torch::Tensor ResizeLike(const torch::Tensor& x, const torch::Tensor& like) {
  if (x.sizes().slice(2) == like.sizes().slice(2)) return x;
  return F::interpolate(
      x, F::InterpolateFuncOptions()
             .size(std::vector<int64_t>(like.sizes().begin() + 2,
                                        like.sizes().end()))
             .mode(torch::kTrilinear)
             .align_corners(true));
}

nn::Sequential MakeFeatureAtt(int64_t volume_channels, int64_t feature_channels,
                              int64_t kernel_size, int64_t stride,
                              int64_t padding) {
  const int64_t hidden = std::max<int64_t>(32, feature_channels / 2);
  return nn::Sequential(
      BasicConv(feature_channels, hidden, /*is_3d=*/false, kernel_size, stride,
                padding),
      nn::Conv2d(nn::Conv2dOptions(hidden, volume_channels, 1)));
}

BasicConv MakeConv3d(int64_t in, int64_t out, int64_t kernel, int64_t stride = 1) {
  return BasicConv(in, out, /*is_3d=*/true, kernel, stride, kernel / 2);
}

}  // namespace

torch::Tensor Conv3d(const torch::Tensor& x, const torch::Tensor& weight,
                     int64_t stride, int64_t padding) {
  const std::vector<int64_t> strides(3, stride), paddings(3, padding), dilation(3, 1);
  if (x.device().is_cpu() && x.scalar_type() == torch::kFloat && weight.size(2) == 1 &&
      weight.size(3) == 1 && weight.size(4) == 1 && stride == 1 && padding == 0) {
    // A pointwise kernel mixes channels only: per image, out = W x over the
    // flattened voxels. oneDNN reordered the 8- and 16-channel 1/4 volumes to
    // its 16-channel blocks and back around each call (the final
    // aggregation's first convolution took 26-104 ms, now 15-16 ms).
    const torch::Tensor rows = x.contiguous().view({x.size(0), x.size(1), -1});
    const torch::Tensor kernel = weight.reshape({weight.size(0), weight.size(1)});
    std::vector<int64_t> sizes = x.sizes().vec();
    sizes[1] = weight.size(0);
    torch::Tensor out = torch::empty(sizes, x.options());
    const torch::Tensor out_rows = out.view({x.size(0), weight.size(0), -1});
    for (int64_t b = 0; b < x.size(0); ++b) {
      torch::Tensor image_out = out_rows[b];
      at::mm_out(image_out, kernel, rows[b]);
    }
    return out;
  }
  if (x.device().is_cpu() && x.scalar_type() == torch::kFloat && at::hasMKLDNN()) {
    return at::mkldnn_convolution(x.contiguous(), weight, torch::Tensor(), paddings,
                                  strides, dilation, /*groups=*/1);
  }
  return torch::conv3d(x, weight, {}, strides, paddings);
}

BasicConvImpl::BasicConvImpl(int64_t in_channels, int64_t out_channels,
                             bool is_3d, int64_t kernel_size, int64_t stride,
                             int64_t padding)
    : stride_(stride), padding_(padding) {
  if (is_3d) {
    conv3d_ = register_module(
        "conv", nn::Conv3d(nn::Conv3dOptions(in_channels, out_channels, kernel_size)
                               .stride(stride)
                               .padding(padding)
                               .bias(false)));
  } else {
    conv2d_ = register_module(
        "conv", nn::Conv2d(nn::Conv2dOptions(in_channels, out_channels, kernel_size)
                               .stride(stride)
                               .padding(padding)
                               .bias(false)));
  }
}

torch::Tensor BasicConvImpl::NormAndActivate(const torch::Tensor& y) const {
  // In place on the norm's fresh result: a volume is 32 MB at 256 x 512.
  torch::Tensor normalized =
      torch::instance_norm(y, {}, {}, {}, {}, /*use_input_stats=*/true,
                           /*momentum=*/0.1, /*eps=*/1e-5, /*cudnn_enabled=*/false);
  return torch::leaky_relu_(normalized, 0.01);
}

torch::Tensor BasicConvImpl::forward(const torch::Tensor& x) {
  return NormAndActivate(
      conv3d_ ? Conv3d(x, conv3d_->weight, stride_, padding_) : conv2d_->forward(x));
}

torch::Tensor BasicConvImpl::ForwardConcatenated(const std::vector<torch::Tensor>& parts) {
  const torch::Tensor& weight = conv3d_ ? conv3d_->weight : conv2d_->weight;
  torch::Tensor sum;
  int64_t channel = 0;
  for (const torch::Tensor& part : parts) {
    const torch::Tensor slice = weight.narrow(1, channel, part.size(1)).contiguous();
    const torch::Tensor y =
        conv3d_ ? Conv3d(part, slice, stride_, padding_)
                : torch::conv2d(part, slice, {}, stride_, padding_);
    sum = sum.defined() ? sum.add_(y) : y;
    channel += part.size(1);
  }
  return NormAndActivate(sum);
}

DoubleFeatureAttImpl::DoubleFeatureAttImpl(int64_t volume_channels,
                                           int64_t feature_channels,
                                           int64_t kernel_size, int64_t stride,
                                           int64_t padding) {
  feat_att_left_ = register_module(
      "feat_att_left", MakeFeatureAtt(volume_channels, feature_channels,
                                      kernel_size, stride, padding));
  feat_att_right_ = register_module(
      "feat_att_right", MakeFeatureAtt(volume_channels, feature_channels,
                                       kernel_size, stride, padding));
}

torch::Tensor DoubleFeatureAttImpl::forward(const torch::Tensor& volume,
                                            const torch::Tensor& features_left,
                                            const torch::Tensor& features_right) {
  // Left gates vary along W_left (last axis), right gates along W_right (2).
  const torch::Tensor left =
      torch::sigmoid(feat_att_left_->forward(features_left)).unsqueeze(2);
  const torch::Tensor right = torch::sigmoid(
      feat_att_right_->forward(features_right).permute({0, 1, 3, 2}).unsqueeze(4));
  return ResizeLike(left * right, volume) * volume;
}

HourglassImpl::HourglassImpl(int64_t in_channels, int64_t out_channels,
                             const std::vector<int64_t>& feature_channels)
    : number_of_scales_(static_cast<int64_t>(feature_channels.size())) {
  if (number_of_scales_ < 3) {
    throw std::runtime_error("Hourglass needs at least 3 scales, got " +
                             std::to_string(number_of_scales_));
  }
  const int64_t n = number_of_scales_;
  // Channels at scale s > 0 are 2 * s * in_channels.
  const auto channels = [in_channels](int64_t scale) {
    return scale == 0 ? in_channels : 2 * scale * in_channels;
  };
  down_layers_ = register_module("down_layers", nn::ModuleList());
  for (int64_t i = 0; i + 1 < n; ++i) {
    down_layers_->push_back(nn::Sequential(
        MakeConv3d(channels(i), channels(i + 1), 3, /*stride=*/2),
        MakeConv3d(channels(i + 1), channels(i + 1), 3)));
  }
  agg_layers_ = register_module("agg_layers", nn::ModuleList());
  for (int64_t i = 0; i + 2 < n; ++i) {
    const int64_t out = channels(n - i - 2);
    agg_layers_->push_back(
        nn::Sequential(MakeConv3d(channels(n - i - 1) + out, out, 1),
                       MakeConv3d(out, out, 3), MakeConv3d(out, out, 3)));
  }
  const int64_t agg_out = channels(1);
  final_agg_ = register_module(
      "final_agg", nn::Sequential(MakeConv3d(in_channels + agg_out, in_channels, 1),
                                  MakeConv3d(in_channels, in_channels, 3),
                                  MakeConv3d(in_channels, out_channels, 3)));
  feature_atts_ = register_module("feature_atts", nn::ModuleList());
  for (int64_t i = 1; i < n; ++i) {
    feature_atts_->push_back(
        DoubleFeatureAtt(channels(i), feature_channels[i], 3, 1, 1));
  }
  feature_atts_up_ = register_module("feature_atts_up", nn::ModuleList());
  for (int64_t i = 1; i + 1 < n; ++i) {
    feature_atts_up_->push_back(DoubleFeatureAtt(
        channels(n - i - 1), feature_channels[n - i - 1], 3, 1, 1));
  }
  final_feature_atts_up_ = register_module(
      "final_feature_atts_up",
      DoubleFeatureAtt(out_channels, feature_channels[0], 3, 1, 1));
}

torch::Tensor HourglassImpl::forward(
    const torch::Tensor& volume, const std::vector<torch::Tensor>& features_left,
    const std::vector<torch::Tensor>& features_right) {
  const torch::Tensor original = volume.permute({0, 1, 4, 2, 3}).contiguous();
  std::vector<torch::Tensor> downsampled;
  torch::Tensor x = original;
  for (int64_t i = 0; i + 1 < number_of_scales_; ++i) {
    x = down_layers_->at<nn::SequentialImpl>(i).forward(x);
    x = feature_atts_->at<DoubleFeatureAttImpl>(i).forward(
        x, features_left[i + 1], features_right[i + 1]);
    downsampled.push_back(x);
  }
  // The official up path aggregates every scale but feeds each step from the
  // downsampled features, so only its last step (1/8 -> 1/4 of the volume)
  // reaches the output: the earlier agg_layers / feature_atts_up are loaded
  // but never run.
  const int64_t last = number_of_scales_ - 3;
  // The concatenations feed 1x1x1 convolutions: split them per part instead
  // of copying the volumes.
  const auto& aggregate = agg_layers_->at<nn::SequentialImpl>(last);
  x = aggregate.ptr<BasicConvImpl>(0)->ForwardConcatenated(
      {ResizeLike(downsampled[1], downsampled[0]), downsampled[0]});
  x = aggregate.ptr<BasicConvImpl>(2)->forward(aggregate.ptr<BasicConvImpl>(1)->forward(x));
  x = feature_atts_up_->at<DoubleFeatureAttImpl>(last).forward(
      x, features_left[1], features_right[1]);

  x = final_agg_->ptr<BasicConvImpl>(0)->ForwardConcatenated({original, ResizeLike(x, original)});
  x = final_agg_->ptr<BasicConvImpl>(2)->forward(final_agg_->ptr<BasicConvImpl>(1)->forward(x));
  x = final_feature_atts_up_->forward(x, features_left[0], features_right[0]);
  return x.permute({0, 1, 3, 4, 2});
}

}  // namespace depth::model
