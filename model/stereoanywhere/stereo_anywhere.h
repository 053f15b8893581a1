// Stereo Anywhere (Bartolomei et al., CVPR 2025) in test mode: a RAFT-Stereo
// network guided by monocular inverse-depth maps of both views.
//
// Inference runs in stages so that a caller can decide the number of GRU
// iterations as it goes:
//
//   StereoAnywhereRun run(model, inputs);   // encoders, volumes, scale/shift
//   run.Iterate(8);                         // GRU updates, any number of calls
//   StereoOutputs out = run.Finish();       // upsampled, cropped outputs
//
// Prepare + Iterate(k) + Finish equals a one-shot k-iteration Infer exactly.
//
// Options of a run (PrepareOptions): the right view (the mirrored pair in the
// same batch, so both views share the iteration count) and the reference's
// vol_downsample memory knob. Bad inputs or options throw StereoAnywhereError
// naming the field.
#ifndef DEPTH_MODEL_STEREOANYWHERE_STEREO_ANYWHERE_H_
#define DEPTH_MODEL_STEREOANYWHERE_STEREO_ANYWHERE_H_

#include <array>
#include <memory>
#include <optional>
#include <stdexcept>
#include <string>
#include <vector>

#include <torch/nn/module.h>
#include <torch/nn/modules/container/modulelist.h>
#include <torch/nn/modules/conv.h>
#include <torch/nn/pimpl.h>
#include <torch/types.h>

#include "model/precision.h"
#include "model/stereoanywhere/config.h"
#include "model/stereoanywhere/correlation.h"
#include "model/stereoanywhere/extractor.h"
#include "model/stereoanywhere/hourglass.h"
#include "model/stereoanywhere/update.h"

namespace depth::model {

class StereoAnywhereError : public std::runtime_error {
 public:
  using std::runtime_error::runtime_error;
};

struct StereoInputs {
  // B x C x H x W float in [0, 1], C = 3 (RGB) or C = 1 for both (monochrome:
  // the reference's 1-channel path, each pair repeated to 3 channels and
  // min-max normalised jointly, eps 1e-4, before the network).
  torch::Tensor left, right;
  torch::Tensor mono_left, mono_right;  // B x 1 x H x W in [0, 1], larger = nearer
};

// All maps B x 1 x H x W at the input resolution.
struct StereoOutputs {
  torch::Tensor disparity;   // left view, pixels, positive
  torch::Tensor confidence;  // in [0, 1]
  torch::Tensor scaled_mono_left, scaled_mono_right;  // mono maps in pixels
  torch::Tensor scale, shift;  // B: disparity / 4 = scale * mono + shift (low res)
  // Only with PrepareOptions::right_view (undefined otherwise):
  torch::Tensor disparity_right;  // right view, pixels, positive
  // The network's soft left-right check (lrc_th of the config, 1) of the final
  // disparity and disparity_right, in (0, 1]: one map per view.
  torch::Tensor stereo_confidence, stereo_confidence_right;
  int iterations = 0;
};

// What Prepare computed, for inspection and tests; "low" is 1 / 4 of the
// padded resolution, volumes are B x C x H x W_left x W_right. With
// right_view the batch is 2B: the direct pairs, then the mirrored ones.
struct StereoIntermediates {
  torch::Tensor padded_left, padded_right, padded_mono_left, padded_mono_right;
  torch::Tensor fnet_left, fnet_right;
  ContextFeatures context;  // raw encoder outputs, before tanh / relu
  torch::Tensor normals_left_low, normals_right_low;
  torch::Tensor hourglass_mono_out, mono_volume_disp, mono_volume_conf;
  torch::Tensor coarse_disp_left_low, coarse_disp_right_low;
  torch::Tensor entropy_conf_left_low, entropy_conf_right_low;
  torch::Tensor softlrc_left_low, softlrc_right_low;
  torch::Tensor conf_left_low, conf_right_low;
  torch::Tensor mono_left_low, mono_right_low;
  torch::Tensor mirror_conf_low, truncate_volume;  // undefined without truncation
};

class StereoAnywhereImpl : public torch::nn::Module {
 public:
  explicit StereoAnywhereImpl(const StereoAnywhereConfig& config = {});

  const StereoAnywhereConfig& config() const { return config_; }

  // Precision of the runs (fp32 by default): under 16-bit autocast the
  // encoders, hourglass and update block convolve in 16 bits, as the
  // reference's --mixed_precision does; the correlations, the mono guidance
  // and the GRU hidden states stay fp32. Throws PrecisionError when the
  // parameters' device cannot run it. It also prepares the update block's
  // weights for the runs (BasicMultiUpdateBlock::PrepareWeights): after
  // loading weights or moving the network, call it again, or each iteration
  // stacks the gate weights itself.
  void set_precision(Precision precision);
  Precision precision() const { return precision_; }

  // After loading weights: folds the context encoder's batch norms into its
  // convolutions (the state dict then no longer matches the checkpoint).
  void FoldBatchNorm();

 private:
  friend class StereoAnywhereRun;

  StereoAnywhereConfig config_;
  Precision precision_ = Precision::kFloat32;
  MultiBasicEncoder cnet_{nullptr};
  torch::nn::ModuleList context_zqr_convs_{nullptr};
  BasicEncoder fnet_{nullptr};
  Hourglass hourglass_mono_{nullptr};
  torch::nn::Conv3d classifier_mono_{nullptr};
  torch::nn::Conv3d classifier_monoconf_{nullptr};
  BasicMultiUpdateBlock update_block_{nullptr};
};
TORCH_MODULE(StereoAnywhere);

struct PrepareOptions {
  // B x 1 x H/4 x W/4 disparity at the padded low resolution (e.g. the previous
  // frame's disparity_low()) that replaces the scaled mono initialisation of
  // the direct pairs (the mirrored pairs of right_view keep theirs).
  torch::Tensor initial_disparity_low;
  // Keep the tensors of StereoIntermediates (memory for volumes).
  bool keep_intermediates = false;
  // Also the right view: the mirrored pairs (both images flipped horizontally
  // and swapped, the mono maps likewise) run in the same batch as the direct
  // ones (B pairs become one network run of 2B), their disparity flipped back.
  // Doubles the cost. Default: off.
  bool right_view = false;
  // The reference's --vol_downsample: the mono volume is aggregated at
  // 1 / 2^vol_downsample of the low resolution and interpolated back. Needs
  // padded sides of at least 32 * 2^vol_downsample pixels. Default: 0.
  int vol_downsample = 0;
};

// One inference in progress. Runs under torch::InferenceMode; the model must
// be in eval mode and outlive the run.
class StereoAnywhereRun {
 public:
  // Validates the inputs (any H x W, batch >= 1) and options, pads the images
  // to multiples of 32, runs the encoders and the mono guidance, and builds
  // the lookups.
  StereoAnywhereRun(StereoAnywhere model, const StereoInputs& inputs,
                    const PrepareOptions& options = {});

  // n further GRU updates (n >= 0).
  void Iterate(int n);

  // Convex upsampling of the current disparity, cropped to the input size.
  // The run can iterate further afterwards.
  StereoOutputs Finish();

  int iterations() const { return iterations_; }
  // Current disparity of the direct pairs at the padded low resolution
  // (B x 1 x H/4 x W/4).
  torch::Tensor disparity_low() const;
  const StereoIntermediates& intermediates() const { return intermediates_; }

 private:
  StereoAnywhere model_;
  int64_t batch_;           // direct pairs; the network batch is 2B with right_view
  bool right_view_;
  int64_t height_, width_;  // input size
  std::array<int64_t, 4> pad_;  // left, right, top, bottom
  std::vector<torch::Tensor> net_;
  std::vector<GateContext> context_;
  std::optional<CorrelationPyramid> stereo_lookup_, mono_lookup_;
  torch::Tensor coords0_, coords1_;  // x coordinates, B x 1 x H/4 x W/4
  torch::Tensor confidence_low_;
  torch::Tensor scaled_mono_left_, scaled_mono_right_;  // padded, full res
  torch::Tensor scale_, shift_;
  int iterations_ = 0;
  StereoIntermediates intermediates_;
};

// Prepare + Iterate(iterations) + Finish.
StereoOutputs Infer(const StereoAnywhere& model, const StereoInputs& inputs,
                    int iterations);

// Builds the network, loads an official checkpoint (.pth or .safetensors,
// "module." prefixes stripped), folds batch norms, moves it to `device`, sets
// eval mode and `precision`. Throws CheckpointError / StereoAnywhereError /
// PrecisionError.
StereoAnywhere LoadStereoAnywhere(const std::string& path, torch::Device device,
                                  const StereoAnywhereConfig& config = {},
                                  Precision precision = Precision::kFloat32);

}  // namespace depth::model

#endif  // DEPTH_MODEL_STEREOANYWHERE_STEREO_ANYWHERE_H_
