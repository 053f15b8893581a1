#include "server/stereoanywhere_engine.h"

#include <exception>
#include <filesystem>

#include <torch/torch.h>

#include "absl/strings/str_cat.h"
#include "model/stereoanywhere/stereo_anywhere.h"
#include "server/torch_tensors.h"

namespace depth::server {
namespace {

class StereoAnywhereEngine final : public StereoEngine {
 public:
  StereoAnywhereEngine(model::StereoAnywhere net, torch::Device device)
      : net_(std::move(net)), device_(device) {}

  absl::StatusOr<std::vector<StereoOutput>> Run(
      absl::Span<const StereoInput* const> batch) override {
    torch::InferenceMode guard;
    std::vector<const cv::Mat*> left, right, mono_left, mono_right;
    for (const StereoInput* in : batch) {
      if (in->mono_left.empty() || in->mono_right.empty()) {
        return absl::InternalError("stereoanywhere needs mono maps for every pair");
      }
      left.push_back(&in->left_rgb);
      right.push_back(&in->right_rgb);
      mono_left.push_back(&in->mono_left);
      mono_right.push_back(&in->mono_right);
    }
    model::StereoInputs inputs;
    inputs.left = ImagesToTensor(left, device_);
    inputs.right = ImagesToTensor(right, device_);
    inputs.mono_left = MapsToTensor(mono_left, device_);
    inputs.mono_right = MapsToTensor(mono_right, device_);
    // Pairs of a batch share their iteration count (the batch key says so).
    const int iterations = batch.front()->iterations;
    const model::StereoOutputs result = model::Infer(net_, inputs, iterations);
    std::vector<StereoOutput> out(batch.size());
    for (size_t i = 0; i < batch.size(); ++i) {
      const auto b = int64_t(i);
      out[i].disparity = TensorToMap(result.disparity, b);
      out[i].confidence = TensorToMap(result.confidence, b);
      out[i].scaled_mono_left = TensorToMap(result.scaled_mono_left, b);
      out[i].scaled_mono_right = TensorToMap(result.scaled_mono_right, b);
      out[i].iterations_run = result.iterations;
    }
    return out;
  }

 private:
  model::StereoAnywhere net_;
  torch::Device device_;
};

class StereoAnywhereFactory final : public StereoEngineFactory {
 public:
  StereoAnywhereFactory(model::StereoAnywhere net, torch::Device device, EngineIdentity identity)
      : net_(std::move(net)), device_(device), identity_(std::move(identity)) {}

  absl::StatusOr<std::unique_ptr<StereoEngine>> CreateInstance() override {
    return std::make_unique<StereoAnywhereEngine>(net_, device_);
  }
  EngineIdentity Identity() const override { return identity_; }
  bool NeedsMono() const override { return true; }
  void InitWorkerThread(int threads_per_worker) const override {
    SetTorchThreads(threads_per_worker);
  }

 private:
  model::StereoAnywhere net_;
  torch::Device device_;
  EngineIdentity identity_;
};

}  // namespace

absl::StatusOr<std::unique_ptr<StereoEngineFactory>> CreateStereoAnywhereEngine(
    const StereoAnywhereEngineOptions& options) {
  if (!std::filesystem::is_regular_file(options.weights)) {
    return absl::NotFoundError(absl::StrCat("--stereo_weights: no file at ", options.weights));
  }
  absl::StatusOr<torch::Device> device = ParseDevice(options.device);
  if (!device.ok()) return device.status();
  try {
    model::StereoAnywhere net = model::LoadStereoAnywhere(options.weights, *device);
    EngineIdentity identity;
    identity.engine = "stereoanywhere";
    identity.model = std::filesystem::path(options.weights).filename().string();
    identity.device = device->str();
    return std::unique_ptr<StereoEngineFactory>(
        new StereoAnywhereFactory(std::move(net), *device, std::move(identity)));
  } catch (const std::exception& e) {
    return absl::InternalError(absl::StrCat("cannot load ", options.weights, ": ", e.what()));
  }
}

}  // namespace depth::server
