#include "server/engines/stereoanywhere_engine.h"

#include <exception>
#include <algorithm>
#include <filesystem>
#include <optional>

#include <torch/torch.h>

#include "absl/strings/str_cat.h"
#include "model/stereoanywhere/stereo_anywhere.h"
#include "server/engines/device_memory.h"
#include "server/engines/iteration_budget.h"
#include "server/engines/memory_model.h"
#include "server/engines/torch_tensors.h"

namespace depth::server {
namespace {

// GRU iterations queued on a CUDA stream between two waits: enough to hide
// the launch gaps, few enough that the budget still cuts close to its
// deadline.
constexpr int kCudaIterationsPerWait = 4;

// What the iteration cost depends on besides the size: the network's batch
// (the right view runs the mirrored pairs in it too) and vol_downsample.
ResolutionKey CostKey(int width, int height, int pairs, const StereoInput& options) {
  return ResolutionKey{width, height, pairs * (options.want_right_view ? 2 : 1),
                       options.vol_downsample};
}

class StereoAnywhereEngine final : public StereoEngine {
 public:
  StereoAnywhereEngine(model::StereoAnywhere net, torch::Device device,
                       std::shared_ptr<IterationCostModel> costs, const Clock& clock)
      : net_(std::move(net)),
        device_(device),
        stream_(WorkerStream(device)),
        costs_(std::move(costs)),
        clock_(clock) {}

  absl::StatusOr<std::vector<StereoOutput>> Run(
      absl::Span<const StereoInput* const> batch) override {
    torch::InferenceMode guard;
    const OnStream on_own_stream(stream_);
    // One autocast scope for the batch: the budget runs one iteration at a
    // time, and each run's own scope would cast the weights again.
    const model::AutocastScope autocast(net_->precision(), device_);
    std::vector<const cv::Mat*> left, right, mono_left, mono_right;
    for (const StereoInput* in : batch) {
      if (in->mono_left.empty() || in->mono_right.empty()) {
        return absl::InternalError("stereoanywhere needs mono maps for every pair");
      }
      // Gray pairs take the network's 1-channel path, colour pairs the RGB one.
      if (in->left_rgb.channels() != in->right_rgb.channels()) {
        return absl::InvalidArgumentError(absl::StrCat(
            "left and right images must both be colour or both gray; left has ",
            in->left_rgb.channels(), " channel(s), right ", in->right_rgb.channels()));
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
    // Pairs of a batch share their iteration count, warm/cold start, right
    // view and vol_downsample (the batch key says so).
    model::PrepareOptions prepare;
    prepare.right_view = batch.front()->want_right_view;
    prepare.vol_downsample = batch.front()->vol_downsample;
    if (!batch.front()->initial_disparity_low.empty()) {
      std::vector<const cv::Mat*> initial;
      for (const StereoInput* in : batch) initial.push_back(&in->initial_disparity_low);
      prepare.initial_disparity_low = MapsToTensor(initial, device_);
    }
    // The batch obeys its tightest deadline (iteration_budget.h). The budget
    // times steps by the wall clock, so each waits for its kernels; on a GPU
    // iterations are queued a few at a time between waits, since draining
    // the stream after each would leave the device idle while the next is
    // launched.
    absl::Time deadline = absl::InfiniteFuture();
    for (const StereoInput* in : batch) deadline = std::min(deadline, in->deadline);
    const int requested = batch.front()->iterations;
    const int minimum = std::min(requested, batch.front()->min_iterations);
    std::optional<model::StereoAnywhereRun> run;
    model::StereoOutputs result;
    BudgetedRun budgeted;
    try {
      budgeted = RunWithinBudget(
          *costs_,
          CostKey(int(inputs.left.size(3)), int(inputs.left.size(2)), int(inputs.left.size(0)),
                  *batch.front()),
          deadline, requested, minimum,
          {[&] {
             run.emplace(net_, inputs, prepare);
             WaitFor(stream_);
           },
           [&] { run->Iterate(1); },
           [&] {
             result = run->Finish();
             WaitFor(stream_);
           },
           [&] { WaitFor(stream_); }},
          clock_, device_.is_cuda() ? kCudaIterationsPerWait : 1);
    } catch (const model::StereoAnywhereError& e) {
      // The network's documented refusal of its inputs or options: what the
      // request asked for (sizes, vol_downsample), not a compute failure.
      return absl::InvalidArgumentError(e.what());
    }
    // One copy back for every map of the batch.
    std::vector<torch::Tensor> maps = {result.disparity, result.confidence,
                                       result.scaled_mono_left, result.scaled_mono_right,
                                       run->disparity_low()};
    if (prepare.right_view) {
      maps.push_back(result.disparity_right);
      maps.push_back(result.stereo_confidence);
    }
    std::vector<std::vector<cv::Mat>> host = TensorsToMaps(maps);
    std::vector<StereoOutput> out(batch.size());
    for (size_t i = 0; i < batch.size(); ++i) {
      out[i].disparity = std::move(host[0][i]);
      out[i].confidence = std::move(host[1][i]);
      out[i].scaled_mono_left = std::move(host[2][i]);
      out[i].scaled_mono_right = std::move(host[3][i]);
      out[i].disparity_low = std::move(host[4][i]);
      if (prepare.right_view) {
        out[i].disparity_right = std::move(host[5][i]);
        out[i].stereo_confidence = std::move(host[6][i]);
      }
      out[i].iterations_run = budgeted.iterations;
      out[i].budget_cut = budgeted.cut;
    }
    return out;
  }

 private:
  model::StereoAnywhere net_;
  torch::Device device_;
  std::optional<c10::Stream> stream_;
  std::shared_ptr<IterationCostModel> costs_;
  const Clock& clock_;
};

// What autocast's 16-bit copies of the network's weights take (0 in fp32).
int64_t AutocastWeightBytes(const model::StereoAnywhereImpl& net) {
  if (net.precision() == model::Precision::kFloat32) return 0;
  int64_t elements = 0;
  for (const torch::Tensor& parameter : net.parameters()) elements += parameter.numel();
  return elements * 2;
}

class StereoAnywhereFactory final : public StereoEngineFactory {
 public:
  StereoAnywhereFactory(model::StereoAnywhere net, torch::Device device, ComputeDevice compute_device,
                        EngineIdentity identity, const Clock& clock)
      : net_(std::move(net)),
        device_(device),
        compute_device_(compute_device),
        identity_(std::move(identity)),
        clock_(clock) {}

  absl::StatusOr<std::unique_ptr<StereoEngine>> CreateInstance() override {
    return std::make_unique<StereoAnywhereEngine>(net_, device_, costs_, clock_);
  }
  std::optional<absl::Duration> EstimateCompute(int width, int height, int batch, int iterations,
                                                const StereoInput& options) const override {
    const std::optional<IterationCost> cost =
        costs_->Estimate(CostKey(width, height, batch, options));
    if (!cost) return std::nullopt;
    return cost->For(iterations);
  }
  std::optional<int64_t> EstimatePeakBytes(int width, int height, int batch,
                                           const StereoInput& options) const override {
    StereoAnywhereMemoryQuery query;
    query.width = width;
    query.height = height;
    query.batch = batch;
    query.vol_downsample = options.vol_downsample;
    query.right_view = options.want_right_view;
    query.autocast_weight_bytes = autocast_weight_bytes_;
    return StereoAnywherePeakBytes(query);
  }
  EngineIdentity Identity() const override { return identity_; }
  ComputeDevice Device() const override { return compute_device_; }
  std::optional<int64_t> DeviceMemoryForBatches() const override {
    return server::DeviceMemoryForBatches(compute_device_);
  }
  bool NeedsMono() const override { return true; }
  void InitWorkerThread(int threads_per_worker) const override {
    SetTorchThreads(threads_per_worker);
  }

 private:
  model::StereoAnywhere net_;
  torch::Device device_;
  ComputeDevice compute_device_;
  EngineIdentity identity_;
  const Clock& clock_;
  const int64_t autocast_weight_bytes_ = AutocastWeightBytes(*net_);
  // Shared by every worker and by the pipeline's admission check.
  std::shared_ptr<IterationCostModel> costs_ = std::make_shared<IterationCostModel>();
};

}  // namespace

absl::StatusOr<std::unique_ptr<StereoEngineFactory>> CreateStereoAnywhereEngine(
    const StereoAnywhereEngineOptions& options) {
  if (!std::filesystem::is_regular_file(options.weights)) {
    return absl::NotFoundError(absl::StrCat("--stereo_weights: no file at ", options.weights));
  }
  absl::StatusOr<torch::Device> device = TorchDeviceFor(options.compute.device);
  if (!device.ok()) return device.status();
  const model::Precision precision = options.compute.precision;
  if (absl::Status s = CheckPrecisionRuns(precision, *device); !s.ok()) return s;
  try {
    model::StereoAnywhere net =
        model::LoadStereoAnywhere(options.weights, *device, {}, precision);
    EngineIdentity identity;
    identity.engine = "stereoanywhere";
    identity.model = std::filesystem::path(options.weights).filename().string();
    identity.device = device->str();
    identity.dtype = model::ComputeDtypeName(precision);
    return std::unique_ptr<StereoEngineFactory>(
        new StereoAnywhereFactory(std::move(net), *device, options.compute.device,
                                  std::move(identity),
                                  options.clock ? *options.clock : RealClock::Get()));
  } catch (const std::exception& e) {
    return absl::InternalError(absl::StrCat("cannot load ", options.weights, ": ", e.what()));
  }
}

}  // namespace depth::server
