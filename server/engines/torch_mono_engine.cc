#include "server/engines/torch_mono_engine.h"

#include <exception>
#include <filesystem>
#include <memory>
#include <string>
#include <utility>

#include <torch/torch.h>

#include "absl/strings/str_cat.h"
#include "model/depth_anything_v2/mono_model.h"
#include "server/engines/device_memory.h"
#include "server/engines/memory_model.h"
#include "server/engines/torch_tensors.h"

namespace depth::server {
namespace {

class TorchMonoEngine final : public MonoEngine {
 public:
  TorchMonoEngine(std::shared_ptr<model::MonoDepthModel> model, torch::Device device)
      : model_(std::move(model)), device_(device), stream_(WorkerStream(device)) {}

  absl::StatusOr<std::vector<cv::Mat>> Run(absl::Span<const cv::Mat* const> images) override {
    torch::InferenceMode guard;
    const OnStream on_own_stream(stream_);
    const torch::Tensor raw = model_->PredictRaw(ImagesToTensor(images, device_));
    return std::move(TensorsToMaps({raw})[0]);
  }

 private:
  std::shared_ptr<model::MonoDepthModel> model_;
  torch::Device device_;
  std::optional<c10::Stream> stream_;
};

class TorchMonoFactory final : public MonoEngineFactory {
 public:
  // native_input_size: the DAv2 input size S, 0 for a TorchScript VFM (its
  // memory is unknown).
  TorchMonoFactory(std::shared_ptr<model::MonoDepthModel> model, torch::Device device,
                   ComputeDevice compute_device, EngineIdentity identity, int native_input_size)
      : model_(std::move(model)),
        device_(device),
        compute_device_(compute_device),
        identity_(std::move(identity)),
        native_input_size_(native_input_size) {}

  absl::StatusOr<std::unique_ptr<MonoEngine>> CreateInstance() override {
    return std::make_unique<TorchMonoEngine>(model_, device_);
  }
  EngineIdentity Identity() const override { return identity_; }
  void InitWorkerThread(int threads_per_worker) const override {
    SetTorchThreads(threads_per_worker);
  }
  std::optional<int64_t> EstimatePeakBytes(int width, int height, int images) const override {
    if (native_input_size_ == 0) return std::nullopt;
    return DepthAnythingV2PeakBytes(identity_.encoder, native_input_size_, width, height, images);
  }
  std::optional<int64_t> DeviceMemoryForBatches() const override {
    return server::DeviceMemoryForBatches(compute_device_);
  }

 private:
  std::shared_ptr<model::MonoDepthModel> model_;
  torch::Device device_;
  ComputeDevice compute_device_;
  EngineIdentity identity_;
  int native_input_size_;
};

// The options checked and the model loaded: the Depth Anything v2 network
// (empty for TorchScript) or the TorchScript model, and the parsed settings.
struct LoadedMono {
  model::DepthAnythingV2 network{nullptr};
  std::shared_ptr<model::MonoDepthModel> torchscript;
  std::string path;
  torch::Device device = torch::kCPU;
  model::Precision precision = model::Precision::kFloat32;
};

absl::StatusOr<LoadedMono> LoadMono(const TorchMonoOptions& options) {
  const bool native = !options.depth_anything_v2_weights.empty();
  if (native == !options.torchscript_path.empty()) {
    return absl::InvalidArgumentError("give --vfm_weights or --vfm_torchscript, exactly one");
  }
  LoadedMono loaded;
  loaded.path = native ? options.depth_anything_v2_weights : options.torchscript_path;
  if (!std::filesystem::is_regular_file(loaded.path)) {
    return absl::NotFoundError(absl::StrCat(native ? "--vfm_weights" : "--vfm_torchscript",
                                            ": no file at ", loaded.path));
  }
  if (native && options.input_size < 14) {
    return absl::InvalidArgumentError(
        absl::StrCat("--vfm_input_size: ", options.input_size, " is below one 14-pixel patch"));
  }
  absl::StatusOr<torch::Device> device = TorchDeviceFor(options.compute.device);
  if (!device.ok()) return device.status();
  loaded.device = *device;
  // TorchScript modules run as they were scripted.
  if (absl::Status s = CheckPrecisionRuns(options.compute.precision, *device); !s.ok()) return s;
  loaded.precision = native ? options.compute.precision : model::Precision::kFloat32;
  try {
    if (native) {
      loaded.network = model::LoadDepthAnythingV2Network(loaded.path);
    } else {
      loaded.torchscript = model::LoadTorchScriptVfm(loaded.path, *device);
    }
  } catch (const std::exception& e) {
    return absl::InternalError(absl::StrCat("cannot load ", loaded.path, ": ", e.what()));
  }
  return loaded;
}

// A factory over the loaded model, Depth Anything v2 in `convention`.
absl::StatusOr<std::unique_ptr<MonoEngineFactory>> FactoryOf(const LoadedMono& loaded,
                                                             const TorchMonoOptions& options,
                                                             model::MonoConvention convention) {
  std::shared_ptr<model::MonoDepthModel> model = loaded.torchscript;
  if (!model) {
    try {
      model = model::WrapDepthAnythingV2(loaded.network, options.input_size, loaded.device,
                                         loaded.precision, convention);
    } catch (const std::exception& e) {
      return absl::InternalError(absl::StrCat("cannot load ", loaded.path, ": ", e.what()));
    }
  }
  EngineIdentity identity;
  identity.engine = loaded.torchscript ? "torchscript" : "depth_anything_v2";
  identity.model = std::filesystem::path(loaded.path).filename().string();
  identity.device = loaded.device.str();
  identity.dtype = model::ComputeDtypeName(loaded.precision);
  identity.encoder = model->Encoder();
  identity.convention = model->Convention();
  return std::unique_ptr<MonoEngineFactory>(
      new TorchMonoFactory(std::move(model), loaded.device, options.compute.device,
                           std::move(identity),
                           loaded.torchscript ? 0 : options.input_size));
}

}  // namespace

absl::StatusOr<TorchMonoEngines> CreateTorchMonoEngines(const TorchMonoOptions& options) {
  absl::StatusOr<LoadedMono> loaded = LoadMono(options);
  if (!loaded.ok()) return loaded.status();
  auto stereo_vfm = FactoryOf(*loaded, options, model::MonoConvention::kStereoAnywhere);
  if (!stereo_vfm.ok()) return stereo_vfm.status();
  auto estimate_mono = FactoryOf(*loaded, options, model::MonoConvention::kUpstream);
  if (!estimate_mono.ok()) return estimate_mono.status();
  return TorchMonoEngines{std::move(*stereo_vfm), std::move(*estimate_mono)};
}

}  // namespace depth::server
