#include "model/stereoanywhere/stereo_anywhere.h"

#include <string>
#include <tuple>
#include <utility>
#include <vector>

#include <torch/torch.h>

#include "model/checkpoint/checkpoint.h"
#include "model/stereoanywhere/guidance.h"

namespace depth::model {
namespace {

namespace nn = torch::nn;
namespace F = torch::nn::functional;
using torch::indexing::None;
using torch::indexing::Slice;

// Padded sizes are multiples of 32: the context encoder's 1/16 level and the
// hourglass' four halvings of the 1/4 volume.
constexpr int64_t kPadMultiple = 32;
// The excitation features span 1/4 .. 1/32 of the input, whatever n_downsample.
constexpr int64_t kCoarsestFeatureLevel = 5;

torch::Tensor Resize(const torch::Tensor& x, int64_t height, int64_t width) {
  return F::interpolate(x, F::InterpolateFuncOptions()
                               .size(std::vector<int64_t>{height, width})
                               .mode(torch::kBilinear)
                               .align_corners(true));
}

// Replicate padding: top/left get half of the padding, rounded down.
std::array<int64_t, 4> PaddingFor(int64_t height, int64_t width) {
  const int64_t pad_h = (kPadMultiple - height % kPadMultiple) % kPadMultiple;
  const int64_t pad_w = (kPadMultiple - width % kPadMultiple) % kPadMultiple;
  return {pad_w / 2, pad_w - pad_w / 2, pad_h / 2, pad_h - pad_h / 2};
}

void CheckMap(const torch::Tensor& map, const char* name, int64_t batch,
              int64_t channels, int64_t height, int64_t width) {
  if (!map.defined() || map.dim() != 4 || map.size(0) != batch ||
      map.size(1) != channels || map.size(2) != height || map.size(3) != width) {
    throw StereoAnywhereError(
        std::string("StereoAnywhere: ") + name + " must be " +
        std::to_string(batch) + " x " + std::to_string(channels) + " x " +
        std::to_string(height) + " x " + std::to_string(width) + ", got " +
        (map.defined() ? c10::str(map.sizes()) : std::string("undefined")));
  }
}

void CheckInputs(const StereoInputs& inputs) {
  const torch::Tensor& left = inputs.left;
  if (!left.defined() || left.dim() != 4 || left.size(0) < 1 ||
      (left.size(1) != 3 && left.size(1) != 1) || left.size(2) < 1 || left.size(3) < 1) {
    throw StereoAnywhereError(
        "StereoAnywhere: left must be B x 3 x H x W (or B x 1 x H x W, monochrome) "
        "with B, H, W >= 1, got " +
        (left.defined() ? c10::str(left.sizes()) : std::string("undefined")));
  }
  const int64_t b = left.size(0), h = left.size(2), w = left.size(3);
  CheckMap(inputs.right, "right", b, left.size(1), h, w);
  CheckMap(inputs.mono_left, "mono_left", b, 1, h, w);
  CheckMap(inputs.mono_right, "mono_right", b, 1, h, w);
}

// The hourglass halves the (downsampled) 1/4 volume three times and its
// coarsest excitation map is 1/32 of that: at least one pixel must remain.
void CheckPaddedVolDownsample(int vol_downsample, int64_t padded_h, int64_t padded_w) {
  if (vol_downsample < 0 || vol_downsample > kMaxVolDownsample) {
    throw StereoAnywhereError("PrepareOptions.vol_downsample: must be in [0, " +
                              std::to_string(kMaxVolDownsample) + "], got " +
                              std::to_string(vol_downsample));
  }
  const int64_t minimum = kPadMultiple << vol_downsample;
  if (padded_h < minimum || padded_w < minimum) {
    throw StereoAnywhereError(
        "PrepareOptions.vol_downsample: " + std::to_string(vol_downsample) +
        " needs padded images of at least " + std::to_string(minimum) + " x " +
        std::to_string(minimum) + " pixels, got " + std::to_string(padded_h) + " x " +
        std::to_string(padded_w));
  }
}

// The pairs as the network sees them, with the mirrored pairs appended when
// the right view is asked for: left input = right image flipped, right input
// = left image flipped, mono maps likewise.
StereoInputs NetworkBatch(const StereoInputs& inputs, bool right_view) {
  if (!right_view) return inputs;
  const auto mirror = [](const torch::Tensor& direct, const torch::Tensor& other) {
    return torch::cat({direct, other.flip({3})}, 0);
  };
  return {mirror(inputs.left, inputs.right), mirror(inputs.right, inputs.left),
          mirror(inputs.mono_left, inputs.mono_right),
          mirror(inputs.mono_right, inputs.mono_left)};
}

// The reference's 1-channel path: each gray pair repeated to 3 channels and
// min-max normalised over both views together, (x - min) / (max - min + 1e-4).
std::pair<torch::Tensor, torch::Tensor> NormalizeGrayPair(const torch::Tensor& left,
                                                          const torch::Tensor& right) {
  constexpr double kEps = 1e-4;
  const int64_t batch = left.size(0);
  const torch::Tensor both = torch::cat({left.reshape({batch, -1}), right.reshape({batch, -1})}, 1);
  const torch::Tensor low = std::get<0>(both.min(1)).view({batch, 1, 1, 1});
  const torch::Tensor high = std::get<0>(both.max(1)).view({batch, 1, 1, 1});
  const torch::Tensor range = high - low + kEps;
  return {((left - low) / range).repeat({1, 3, 1, 1}),
          ((right - low) / range).repeat({1, 3, 1, 1})};
}

// Nearest downsampling by an integer step as the reference's interpolate
// (mode nearest, scale_factor 1 / step): source index step * i, floor(n / step)
// samples per axis.
torch::Tensor Subsample(const torch::Tensor& x, int64_t step) {
  return x.index({Slice(), Slice(), Slice(0, None, step), Slice(0, None, step)})
      .narrow(2, 0, x.size(2) / step)
      .narrow(3, 0, x.size(3) / step);
}

torch::Tensor ResizeVolume(const torch::Tensor& volume, int64_t height, int64_t width_left,
                           int64_t width_right) {
  return F::interpolate(volume, F::InterpolateFuncOptions()
                                    .size(std::vector<int64_t>{height, width_left, width_right})
                                    .mode(torch::kTrilinear)
                                    .align_corners(true));
}

torch::Tensor Crop(const torch::Tensor& x, const std::array<int64_t, 4>& pad,
                   int64_t height, int64_t width) {
  return x.index({Slice(), Slice(), Slice(pad[2], pad[2] + height),
                  Slice(pad[0], pad[0] + width)});
}

}  // namespace

StereoAnywhereImpl::StereoAnywhereImpl(const StereoAnywhereConfig& config)
    : config_(config) {
  const int64_t hidden = config.hidden_dim;
  cnet_ = register_module("cnet", MultiBasicEncoder(hidden, NormKind::kBatch,
                                                    config.n_downsample));
  context_zqr_convs_ = register_module("context_zqr_convs", nn::ModuleList());
  for (int level = 0; level < 3; ++level) {
    context_zqr_convs_->push_back(
        nn::Conv2d(nn::Conv2dOptions(hidden, 3 * hidden, 3).padding(1)));
  }
  fnet_ = register_module(
      "fnet", BasicEncoder(256, NormKind::kInstance, config.n_downsample));
  // Each scale's excitation comes from the single-channel mono map itself.
  hourglass_mono_ = register_module(
      "hourglass_mono",
      Hourglass(config.vol_n_masks, config.volume_channels,
                std::vector<int64_t>(kCoarsestFeatureLevel - config.n_downsample + 1, 1)));
  const auto classifier = [&config] {
    return nn::Conv3d(
        nn::Conv3dOptions(config.volume_channels, 1, 3).padding(1).bias(false));
  };
  classifier_mono_ = register_module("classifier_mono", classifier());
  classifier_monoconf_ = register_module("classifier_monoconf", classifier());
  update_block_ = register_module(
      "update_block",
      BasicMultiUpdateBlock(config.corr_levels * (2 * config.corr_radius + 1),
                            config.encoder_output_dim, hidden, config.n_downsample));
}

void StereoAnywhereImpl::FoldBatchNorm() { cnet_->FoldBatchNorm(); }

void StereoAnywhereImpl::set_precision(Precision precision) {
  CheckPrecisionSupported(precision, parameters().front().device());
  precision_ = precision;
  update_block_->PrepareWeights(ComputeDtype(precision));
}

StereoAnywhereRun::StereoAnywhereRun(StereoAnywhere model,
                                     const StereoInputs& direct_inputs,
                                     const PrepareOptions& options)
    : model_(std::move(model)) {
  CheckInputs(direct_inputs);
  torch::InferenceMode inference_mode;
  const StereoAnywhereConfig& config = model_->config();
  const torch::Device device = model_->parameters().front().device();
  const torch::TensorOptions float_options =
      torch::TensorOptions().dtype(torch::kFloat).device(device);
  const AutocastScope autocast(model_->precision(), device);
  // The correlations in fp32 whatever the precision (dot products of 256
  // channels lose most of their digits in 16 bits); ~1% of the flops.
  const auto fp32_correlation = [&device](const torch::Tensor& a, const torch::Tensor& b) {
    const AutocastScope fp32(Precision::kFloat32, device);
    return RowCorrelation(a.to(torch::kFloat), b.to(torch::kFloat));
  };
  batch_ = direct_inputs.left.size(0);
  right_view_ = options.right_view;
  const StereoInputs inputs = NetworkBatch(direct_inputs, right_view_);
  const int64_t batch = inputs.left.size(0);
  height_ = inputs.left.size(2);
  width_ = inputs.left.size(3);
  // The mirrored pairs have the same size, hence the same padding.
  pad_ = PaddingFor(height_, width_);
  const auto pad = [&](const torch::Tensor& x) {
    return torch::replication_pad2d(x.to(float_options), pad_);
  };
  torch::Tensor left = pad(inputs.left), right = pad(inputs.right);
  if (left.size(1) == 1) std::tie(left, right) = NormalizeGrayPair(left, right);
  const torch::Tensor mono_left = pad(inputs.mono_left);
  const torch::Tensor mono_right = pad(inputs.mono_right);
  const int64_t padded_h = left.size(2), padded_w = left.size(3);
  const int64_t low_h = padded_h >> config.n_downsample;
  const int64_t low_w = padded_w >> config.n_downsample;
  if (options.initial_disparity_low.defined()) {
    CheckMap(options.initial_disparity_low, "initial_disparity_low", batch_, 1,
             low_h, low_w);
  }
  const int vol_downsample = options.vol_downsample;
  CheckPaddedVolDownsample(vol_downsample, padded_h, padded_w);

  // Context: hidden states and the per-gate context terms of each GRU level.
  const ContextFeatures context = model_->cnet_->forward(mono_left.repeat({1, 3, 1, 1}));
  for (size_t level = 0; level < context.hidden.size(); ++level) {
    // The update block runs channels-last throughout (see Iterate).
    net_.push_back(torch::tanh(context.hidden[level])
                       .to(torch::kFloat)
                       .contiguous(torch::MemoryFormat::ChannelsLast));
    const torch::Tensor gates =
        model_->context_zqr_convs_->at<nn::Conv2dImpl>(level).forward(
            torch::relu(context.context[level]));
    const int64_t hidden = config.hidden_dim;
    context_.push_back({gates.narrow(1, 0, 2 * hidden), gates.narrow(1, 2 * hidden, hidden)});
  }

  // Stereo volume from the image features of both views in one batch.
  const auto features =
      model_->fnet_->forward(torch::cat({2 * left - 1, 2 * right - 1}, 0)).chunk(2, 0);
  torch::Tensor stereo_volume = fp32_correlation(features[0], features[1]);

  // Mono volume from surface normals, split into depth bins and aggregated.
  const torch::Tensor mono_left_low = Resize(mono_left, low_h, low_w);
  const torch::Tensor mono_right_low = Resize(mono_right, low_h, low_w);
  const double normal_gain = static_cast<double>(low_w) / config.normal_gain;
  const torch::Tensor normals_left = EstimateNormals(mono_left_low, normal_gain);
  const torch::Tensor normals_right = EstimateNormals(mono_right_low, normal_gain);
  const torch::Tensor mono_volume = 1.73 * fp32_correlation(normals_left, normals_right);
  // With vol_downsample v the hourglass works at 1 / 2^v of the low
  // resolution: the volume trilinearly, the depth masks by nearest samples,
  // and its excitation maps from the mono maps first brought to 1 / 2^v.
  const int64_t vol_step = int64_t{1} << vol_downsample;
  const auto excitation_source = [&](const torch::Tensor& mono) {
    return vol_downsample == 0
               ? mono
               : Resize(mono, padded_h >> vol_downsample, padded_w >> vol_downsample);
  };
  const torch::Tensor excitation_source_left = excitation_source(mono_left);
  const torch::Tensor excitation_source_right = excitation_source(mono_right);
  std::vector<torch::Tensor> excitation_left, excitation_right;
  for (int64_t level = config.n_downsample; level <= kCoarsestFeatureLevel; ++level) {
    const int64_t h = excitation_source_left.size(2) >> level;
    const int64_t w = excitation_source_left.size(3) >> level;
    excitation_left.push_back(Resize(excitation_source_left, h, w));
    excitation_right.push_back(Resize(excitation_source_right, h, w));
  }
  const torch::Tensor vol_mono_volume =
      vol_downsample == 0
          ? mono_volume
          : ResizeVolume(mono_volume, low_h / vol_step, low_w / vol_step, low_w / vol_step);
  const torch::Tensor masked_mono_volume =
      vol_mono_volume *
      Subsample(DepthBins(mono_left_low, config.vol_n_masks), vol_step).unsqueeze(4) *
      Subsample(DepthBins(mono_right_low, config.vol_n_masks), vol_step).unsqueeze(3);
  const torch::Tensor aggregated = model_->hourglass_mono_->forward(
      masked_mono_volume, excitation_left, excitation_right);
  // Both classifiers read the same volume: one convolution with two outputs.
  const torch::Tensor classified =
      Conv3d(aggregated,
             torch::cat({model_->classifier_mono_->weight,
                         model_->classifier_monoconf_->weight}),
             /*stride=*/1, /*padding=*/1)
          .to(torch::kFloat);
  const torch::Tensor classified_low =
      vol_downsample == 0 ? classified : ResizeVolume(classified, low_h, low_w, low_w);
  const torch::Tensor mono_volume_disp = classified_low.narrow(1, 0, 1);
  const torch::Tensor mono_volume_conf = classified_low.narrow(1, 1, 1);

  // Coarse mono-volume disparities and their confidence.
  const torch::Tensor coarse_left = LeftDisparity(mono_volume_disp);
  const torch::Tensor coarse_right = RightDisparity(mono_volume_disp);
  const torch::Tensor entropy_left = LeftEntropyConfidence(mono_volume_conf);
  const torch::Tensor entropy_right = RightEntropyConfidence(mono_volume_conf);
  const auto [lrc_left, lrc_right] =
      SoftLeftRightCheck(coarse_left, coarse_right, config.lrc_th);
  const torch::Tensor conf_left = entropy_left * lrc_left;
  const torch::Tensor conf_right = entropy_right * lrc_right;

  // Mono maps in disparity units, one fit per pair over both views.
  std::tie(scale_, shift_) = FitScaleShift(torch::cat({mono_left_low, mono_right_low}, 1),
                                           torch::cat({coarse_left, coarse_right}, 1),
                                           torch::cat({conf_left, conf_right}, 1));
  const torch::Tensor scale = scale_.view({batch, 1, 1, 1});
  const torch::Tensor shift = shift_.view({batch, 1, 1, 1});
  const torch::Tensor scaled_left_low = scale * mono_left_low + shift;
  const torch::Tensor scaled_right_low = scale * mono_right_low + shift;
  const double factor = static_cast<double>(int64_t{1} << config.n_downsample);
  scaled_mono_left_ = (scale * mono_left + shift) * factor;
  scaled_mono_right_ = (scale * mono_right + shift) * factor;

  torch::Tensor mirror_conf, truncate_volume;
  if (config.use_truncate_vol) {
    const torch::Tensor lrc_scaled_left =
        SoftLeftRightCheck(scaled_left_low, scaled_right_low, config.lrc_th).first;
    mirror_conf = MirrorConfidence(coarse_left, scaled_left_low, conf_left,
                                   lrc_scaled_left, config.mirror_conf_th);
    truncate_volume =
        TruncationVolume(scaled_left_low, mirror_conf, config.mirror_attenuation);
    stereo_volume = truncate_volume * stereo_volume;
  }
  stereo_lookup_.emplace(stereo_volume, config.corr_levels, config.corr_radius);
  mono_lookup_.emplace(mono_volume_disp, config.corr_levels, config.corr_radius);

  coords0_ = torch::arange(low_w, float_options)
                 .view({1, 1, 1, low_w})
                 .expand({batch, 1, low_h, low_w})
                 .contiguous();
  torch::Tensor initial_disparity = scaled_left_low;
  if (options.initial_disparity_low.defined()) {
    const torch::Tensor given = options.initial_disparity_low.to(float_options);
    initial_disparity = right_view_ ? torch::cat({given, scaled_left_low.narrow(0, batch_, batch_)})
                                    : given;
  }
  coords1_ = coords0_ - initial_disparity;
  confidence_low_ = conf_left;

  if (options.keep_intermediates) {
    intermediates_ = StereoIntermediates{
        left, right, mono_left, mono_right, features[0], features[1], context,
        normals_left, normals_right, aggregated, mono_volume_disp, mono_volume_conf,
        coarse_left, coarse_right, entropy_left, entropy_right, lrc_left, lrc_right,
        conf_left, conf_right, mono_left_low, mono_right_low, mirror_conf,
        truncate_volume};
  }
}

void StereoAnywhereRun::Iterate(int n) {
  if (n < 0) {
    throw StereoAnywhereError("StereoAnywhere: negative iteration count " +
                              std::to_string(n));
  }
  torch::InferenceMode inference_mode;
  const AutocastScope autocast(model_->precision(), coords1_.device());
  for (int i = 0; i < n; ++i) {
    const torch::Tensor stereo_corr = stereo_lookup_->Lookup(coords1_);
    const torch::Tensor mono_corr = mono_lookup_->Lookup(coords1_);
    // Rows are rectified: the vertical flow stays zero. Channels-last like the
    // hidden states and lookups: LibTorch's channel concatenation of NCHW
    // maps is far slower.
    const torch::Tensor flow =
        torch::cat({coords1_ - coords0_, torch::zeros_like(coords0_)}, 1)
            .contiguous(torch::MemoryFormat::ChannelsLast);
    const torch::Tensor delta =
        model_->update_block_->forward(net_, context_, stereo_corr, mono_corr, flow);
    coords1_ = coords1_ + delta.narrow(1, 0, 1).to(torch::kFloat);
    ++iterations_;
  }
}

torch::Tensor StereoAnywhereRun::disparity_low() const {
  return (coords0_ - coords1_).narrow(0, 0, batch_);
}

StereoOutputs StereoAnywhereRun::Finish() {
  torch::InferenceMode inference_mode;
  const int64_t factor = int64_t{1} << model_->config().n_downsample;
  torch::Tensor mask;
  {
    const AutocastScope autocast(model_->precision(), coords1_.device());
    mask = model_->update_block_->UpsampleMask(net_[0]).to(torch::kFloat);
  }
  const torch::Tensor disparity =
      Crop(-ConvexUpsample(coords1_ - coords0_, mask, factor), pad_, height_, width_);
  const auto direct = [this](const torch::Tensor& x) { return x.narrow(0, 0, batch_); };
  const torch::Tensor confidence =
      Resize(direct(confidence_low_), factor * confidence_low_.size(2),
             factor * confidence_low_.size(3));
  StereoOutputs outputs;
  outputs.disparity = direct(disparity);
  outputs.confidence = Crop(confidence, pad_, height_, width_);
  outputs.scaled_mono_left = Crop(direct(scaled_mono_left_), pad_, height_, width_);
  outputs.scaled_mono_right = Crop(direct(scaled_mono_right_), pad_, height_, width_);
  outputs.scale = direct(scale_);
  outputs.shift = direct(shift_);
  if (right_view_) {
    outputs.disparity_right = disparity.narrow(0, batch_, batch_).flip({3});
    std::tie(outputs.stereo_confidence, outputs.stereo_confidence_right) =
        SoftLeftRightCheck(outputs.disparity, outputs.disparity_right,
                           model_->config().lrc_th);
  }
  outputs.iterations = iterations_;
  return outputs;
}

StereoOutputs Infer(const StereoAnywhere& model, const StereoInputs& inputs,
                    int iterations) {
  StereoAnywhereRun run(model, inputs);
  run.Iterate(iterations);
  return run.Finish();
}

StereoAnywhere LoadStereoAnywhere(const std::string& path, torch::Device device,
                                  const StereoAnywhereConfig& config,
                                  Precision precision) {
  // Refused before the file is read.
  CheckPrecisionSupported(precision, device);
  StereoAnywhere model(config);
  LoadStateDict(*model, ReadCheckpoint(path));
  model->FoldBatchNorm();
  model->to(device);
  model->eval();
  model->set_precision(precision);
  return model;
}

}  // namespace depth::model
