// Monocular "vision foundation models" (VFMs) behind one interface: the native
// Depth Anything v2 and any TorchScript module following the contract in
// README.md. Both give relative inverse depth (larger = nearer).
#ifndef DEPTH_MODEL_DEPTH_ANYTHING_V2_MONO_MODEL_H_
#define DEPTH_MODEL_DEPTH_ANYTHING_V2_MONO_MODEL_H_

#include <memory>
#include <stdexcept>
#include <string>
#include <utility>

#include <torch/types.h>

#include "model/depth_anything_v2/depth_anything_v2.h"
#include "model/precision.h"

namespace depth::model {

// A VFM that cannot be loaded, or whose input or output breaks the contract.
class MonoModelError : public std::runtime_error {
 public:
  using std::runtime_error::runtime_error;
};

// Relative inverse depth (larger = nearer) from RGB, one map per image.
// PredictRaw may be called from several threads at once; it runs under
// InferenceMode by itself.
class MonoDepthModel {
 public:
  virtual ~MonoDepthModel() = default;
  // rgb01: B x 3 x H x W float in [0,1]. Returns B x H x W raw (unnormalised)
  // maps at H x W, on the device of rgb01. Batch both views of a pair together:
  // one forward is cheaper than two. Throws MonoModelError for other shapes.
  virtual torch::Tensor PredictRaw(const torch::Tensor& rgb01) = 0;
  virtual std::string Name() const = 0;     // "depth_anything_v2_vits", "torchscript:<file>"
  virtual std::string Encoder() const = 0;  // "vits" / "vitb" / "vitl", or "" if not DAv2
  // MonoConventionName of a Depth Anything v2 ("stereo_anywhere", "upstream"),
  // "" for a TorchScript module (its own processing).
  virtual std::string Convention() const = 0;
};

// The network of an official Depth Anything v2 state dict (.pth or
// .safetensors, fp32 or fp16; kept in fp32), the encoder told by the tensor
// shapes, on the CPU. One network can back several MonoDepthModels (one per
// convention, say) through WrapDepthAnythingV2. Throws CheckpointError.
DepthAnythingV2 LoadDepthAnythingV2Network(const std::string& path);

// Depth Anything v2 from an official state dict (LoadDepthAnythingV2Network).
// input_size is the reference's S (518 by default; images are scaled to cover
// S x S). `precision` other than fp32 runs the forward under autocast (maps
// are returned in float either way). `convention`: Stereo Anywhere's copy (the
// stereo pipeline's VFM) or upstream's infer_image (a standalone monocular
// request), see mono_convention.h. Throws CheckpointError for unreadable or
// mismatching files, PrecisionError for a precision the device cannot run.
std::unique_ptr<MonoDepthModel> LoadDepthAnythingV2(
    const std::string& path, int input_size, torch::Device device,
    Precision precision = Precision::kFloat32,
    MonoConvention convention = MonoConvention::kStereoAnywhere);

// A Depth Anything v2 network built or loaded by the caller (randomly
// initialised for timing, or shared with another convention), moved to
// `device` in eval mode, behind the same interface.
std::unique_ptr<MonoDepthModel> WrapDepthAnythingV2(
    DepthAnythingV2 net, int input_size, torch::Device device,
    Precision precision = Precision::kFloat32,
    MonoConvention convention = MonoConvention::kStereoAnywhere);

// A TorchScript module: float RGB in [0,1], B x 3 x H x W, in; B x H x W or
// B x 1 x H x W relative inverse depth out, at the input's H x W. Throws
// MonoModelError when the file cannot be loaded; its PredictRaw throws
// MonoModelError when the output breaks the contract.
std::unique_ptr<MonoDepthModel> LoadTorchScriptVfm(const std::string& path,
                                                   torch::Device device);

// (m - min) / (max - min) with min and max over both views of each pair:
// left[i] and right[i] (B x H x W each, or any B x ...) are normalised
// together, pair by pair. Returns {left, right}. A constant pair maps to 0.
std::pair<torch::Tensor, torch::Tensor> NormalizePairJointly(const torch::Tensor& left,
                                                             const torch::Tensor& right);

// (m - min) / (max - min) of each map alone; raw is B x H x W (or any B x ...).
torch::Tensor NormalizeEach(const torch::Tensor& raw);

}  // namespace depth::model

#endif  // DEPTH_MODEL_DEPTH_ANYTHING_V2_MONO_MODEL_H_
