#include "model/depth_anything_v2/mono_model.h"

#include <filesystem>
#include <vector>

#include <torch/csrc/jit/serialization/import.h>
#include <torch/nn/functional/upsampling.h>

#include "model/checkpoint/checkpoint.h"
#include "model/depth_anything_v2/depth_anything_v2.h"
#include "model/depth_anything_v2/preprocess.h"

namespace depth::model {

namespace {

void CheckRgbBatch(const torch::Tensor& rgb01) {
  if (!rgb01.defined() || rgb01.dim() != 4 || rgb01.size(1) != 3 ||
      !rgb01.is_floating_point()) {
    throw MonoModelError("a VFM takes float B x 3 x H x W RGB in [0, 1], got " +
                         (rgb01.defined() ? c10::str(rgb01.scalar_type(), " ",
                                                     rgb01.sizes())
                                          : std::string("an undefined tensor")));
  }
}

class DepthAnythingV2Vfm final : public MonoDepthModel {
 public:
  DepthAnythingV2Vfm(DepthAnythingV2 net, int input_size, torch::Device device,
                     Precision precision, MonoConvention convention)
      : net_(std::move(net)),
        input_size_(input_size),
        device_(device),
        precision_(precision),
        convention_(convention) {}

  torch::Tensor PredictRaw(const torch::Tensor& rgb01) override {
    CheckRgbBatch(rgb01);
    c10::InferenceMode inference;
    const AutocastScope autocast(precision_, device_);
    const ImageSize image{rgb01.size(2), rgb01.size(3)};
    const torch::Tensor input = PrepareVfmInput(
        rgb01.to(device_, torch::kFloat),
        LowerBoundResizeShape(image, {input_size_, input_size_}), convention_);
    namespace F = torch::nn::functional;
    // Back to float before resizing, whatever the precision of the network.
    const torch::Tensor raw = F::interpolate(
        net_->forward(input, convention_).to(torch::kFloat).unsqueeze(1),
        F::InterpolateFuncOptions()
            .size(std::vector<int64_t>{image.height, image.width})
            .mode(torch::kBilinear)
            .align_corners(convention_ == MonoConvention::kUpstream));
    return raw.squeeze(1).to(rgb01.device());
  }

  std::string Name() const override { return "depth_anything_v2_" + Encoder(); }
  std::string Encoder() const override { return net_->config().encoder; }
  std::string Convention() const override { return MonoConventionName(convention_); }

 private:
  DepthAnythingV2 net_;
  int64_t input_size_;
  torch::Device device_;
  Precision precision_;
  MonoConvention convention_;
};

class TorchScriptVfm final : public MonoDepthModel {
 public:
  TorchScriptVfm(torch::jit::Module module, std::string name, torch::Device device)
      : module_(std::move(module)), name_(std::move(name)), device_(device) {}

  torch::Tensor PredictRaw(const torch::Tensor& rgb01) override {
    CheckRgbBatch(rgb01);
    c10::InferenceMode inference;
    const c10::IValue output =
        module_.forward({rgb01.to(device_, torch::kFloat)});
    if (!output.isTensor()) {
      throw MonoModelError(name_ + " returned a " + output.tagKind() +
                           ", not a tensor");
    }
    torch::Tensor depth = output.toTensor();
    if (depth.dim() == 4 && depth.size(1) == 1) depth = depth.squeeze(1);
    if (depth.dim() != 3 || depth.size(0) != rgb01.size(0) ||
        depth.size(1) != rgb01.size(2) || depth.size(2) != rgb01.size(3)) {
      throw MonoModelError(name_ + " returned " + c10::str(depth.sizes()) +
                           " for input " + c10::str(rgb01.sizes()) +
                           "; expected B x H x W or B x 1 x H x W");
    }
    return depth.to(rgb01.device(), torch::kFloat);
  }

  std::string Name() const override { return name_; }
  std::string Encoder() const override { return ""; }
  std::string Convention() const override { return ""; }

 private:
  torch::jit::Module module_;
  std::string name_;
  torch::Device device_;
};

// Min-max normalisation of each row of a B x N view.
torch::Tensor NormalizeRows(const torch::Tensor& rows) {
  const torch::Tensor low = std::get<0>(rows.min(1, /*keepdim=*/true));
  const torch::Tensor high = std::get<0>(rows.max(1, /*keepdim=*/true));
  // A constant map has no range: give 0 rather than NaN.
  const torch::Tensor range = high - low;
  return (rows - low) / torch::where(range > 0, range, torch::ones_like(range));
}

// Before any file is read.
void CheckVfmOptions(int input_size, const torch::Device& device, Precision precision) {
  if (input_size <= 0) {
    throw MonoModelError("VFM input size must be positive, got " +
                         std::to_string(input_size));
  }
  CheckPrecisionSupported(precision, device);
}

}  // namespace

DepthAnythingV2 LoadDepthAnythingV2Network(const std::string& path) {
  const NamedTensors state_dict = ReadCheckpoint(path);
  DepthAnythingV2 net(DepthAnythingV2ConfigFor(InferDepthAnythingV2Encoder(state_dict)));
  LoadStateDict(*net, state_dict);
  return net;
}

std::unique_ptr<MonoDepthModel> LoadDepthAnythingV2(const std::string& path,
                                                    int input_size,
                                                    torch::Device device,
                                                    Precision precision,
                                                    MonoConvention convention) {
  CheckVfmOptions(input_size, device, precision);
  return WrapDepthAnythingV2(LoadDepthAnythingV2Network(path), input_size, device,
                             precision, convention);
}

std::unique_ptr<MonoDepthModel> WrapDepthAnythingV2(DepthAnythingV2 net, int input_size,
                                                    torch::Device device,
                                                    Precision precision,
                                                    MonoConvention convention) {
  CheckVfmOptions(input_size, device, precision);
  net->eval();
  net->to(device);
  const c10::ScalarType dtype = ComputeDtype(precision);
  const c10::ScalarType lowered = net->product_weight_dtype();
  if (lowered != torch::kFloat && lowered != dtype) {
    throw MonoModelError("this Depth Anything v2 network's weights were lowered to " +
                         std::string(c10::toString(lowered)) + " for another model; " +
                         PrecisionName(precision) + " needs a network of its own");
  }
  // Once, here: autocast would cast every weight again on every forward.
  if (dtype != torch::kFloat) net->LowerProductWeights(dtype);
  return std::make_unique<DepthAnythingV2Vfm>(std::move(net), input_size, device,
                                              precision, convention);
}

std::unique_ptr<MonoDepthModel> LoadTorchScriptVfm(const std::string& path,
                                                   torch::Device device) {
  torch::jit::Module module;
  try {
    module = torch::jit::load(path, device);
  } catch (const c10::Error& error) {
    throw MonoModelError("cannot load TorchScript VFM " + path + ": " +
                         error.what_without_backtrace());
  }
  module.eval();
  return std::make_unique<TorchScriptVfm>(
      std::move(module),
      "torchscript:" + std::filesystem::path(path).filename().string(), device);
}

std::pair<torch::Tensor, torch::Tensor> NormalizePairJointly(const torch::Tensor& left,
                                                             const torch::Tensor& right) {
  if (!left.defined() || !right.defined() || left.sizes() != right.sizes() ||
      left.dim() < 2) {
    throw MonoModelError("pair normalisation needs two B x ... maps of one shape");
  }
  const int64_t batch = left.size(0);
  const torch::Tensor joint =
      NormalizeRows(torch::cat({left.reshape({batch, -1}), right.reshape({batch, -1})}, 1));
  const auto halves = joint.chunk(2, 1);
  return {halves[0].reshape(left.sizes()), halves[1].reshape(right.sizes())};
}

torch::Tensor NormalizeEach(const torch::Tensor& raw) {
  if (!raw.defined() || raw.dim() < 2) {
    throw MonoModelError("per-map normalisation needs a B x ... tensor");
  }
  return NormalizeRows(raw.reshape({raw.size(0), -1})).reshape(raw.sizes());
}

}  // namespace depth::model
