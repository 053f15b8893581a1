// Times the native networks on synthetic inputs and prints key=value lines:
//
//   depth_model_bench --stereo_weights=PATH --height=H --width=W --iters=N
//                     --repeats=R --threads=T [--batch=B] [--device=cpu|cuda]
//                     [--vfm_weights=PATH --vfm_input_size=S]
//
// Each *_ms value is the minimum over the repeats, after one warm-up run.
// Without --stereo_weights the network keeps its random initialisation.
#include <algorithm>
#include <chrono>
#include <cstdlib>
#include <functional>
#include <iostream>
#include <limits>
#include <map>
#include <optional>
#include <stdexcept>
#include <string>

#include <torch/cuda.h>
#include <torch/torch.h>

#include "model/depth_anything_v2/mono_model.h"
#include "model/stereoanywhere/stereo_anywhere.h"

namespace {

using depth::model::StereoAnywhereRun;

class Flags {
 public:
  Flags(int argc, char** argv) {
    for (int i = 1; i < argc; ++i) {
      const std::string arg = argv[i];
      const size_t eq = arg.find('=');
      if (arg.rfind("--", 0) != 0 || eq == std::string::npos) {
        throw std::invalid_argument("expected --name=value, got " + arg);
      }
      values_[arg.substr(2, eq - 2)] = arg.substr(eq + 1);
    }
  }

  std::string String(const std::string& name, const std::string& fallback) const {
    const auto it = values_.find(name);
    return it == values_.end() ? fallback : it->second;
  }
  int Int(const std::string& name, int fallback) const {
    const auto it = values_.find(name);
    return it == values_.end() ? fallback : std::stoi(it->second);
  }

 private:
  std::map<std::string, std::string> values_;
};

// Milliseconds of fn(), waiting for the device to finish.
double TimeMs(const torch::Device& device, const std::function<void()>& fn) {
  const auto start = std::chrono::steady_clock::now();
  fn();
  if (device.is_cuda()) torch::cuda::synchronize();
  return std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() -
                                                   start)
      .count();
}

// Smooth mono maps and noisy images: enough structure for every stage to run
// its full cost.
depth::model::StereoInputs SyntheticInputs(int batch, int height, int width,
                                           const torch::Device& device) {
  torch::manual_seed(0);
  const auto options = torch::TensorOptions().device(device);
  const torch::Tensor ramp =
      torch::linspace(0, 1, width, options).view({1, 1, 1, width}).expand(
          {batch, 1, height, width});
  return {torch::rand({batch, 3, height, width}, options),
          torch::rand({batch, 3, height, width}, options), ramp.contiguous(),
          ramp.flip({3}).contiguous()};
}

void BenchStereo(const Flags& flags, const torch::Device& device) {
  const int height = flags.Int("height", 256), width = flags.Int("width", 512);
  const int iters = flags.Int("iters", 32), repeats = flags.Int("repeats", 3);
  const int batch = flags.Int("batch", 1);
  const std::string weights = flags.String("stereo_weights", "");
  depth::model::StereoAnywhere model{nullptr};
  if (weights.empty()) {
    model = depth::model::StereoAnywhere();
    model->to(device);
    model->eval();
  } else {
    model = depth::model::LoadStereoAnywhere(weights, device);
  }
  const depth::model::StereoInputs inputs =
      SyntheticInputs(batch, height, width, device);

  double best_total = std::numeric_limits<double>::infinity();
  double best_prepare = best_total, best_iterate = best_total, best_finish = best_total;
  for (int repeat = 0; repeat <= repeats; ++repeat) {
    std::optional<StereoAnywhereRun> run;
    const double prepare = TimeMs(device, [&] { run.emplace(model, inputs); });
    const double iterate = TimeMs(device, [&] { run->Iterate(iters); });
    const double finish = TimeMs(device, [&] { run->Finish(); });
    if (repeat == 0) continue;  // warm-up
    best_total = std::min(best_total, prepare + iterate + finish);
    best_prepare = std::min(best_prepare, prepare);
    best_iterate = std::min(best_iterate, iterate);
    best_finish = std::min(best_finish, finish);
  }
  std::cout << "stereo_height=" << height << "\nstereo_width=" << width
            << "\nstereo_batch=" << batch << "\nstereo_iters=" << iters
            << "\nstereo_prepare_ms=" << best_prepare
            << "\nstereo_iterate_ms=" << best_iterate
            << "\nstereo_per_iteration_ms=" << best_iterate / std::max(iters, 1)
            << "\nstereo_finish_ms=" << best_finish
            << "\nstereo_forward_ms=" << best_total << "\n";
}

void BenchVfm(const Flags& flags, const torch::Device& device) {
  const int height = flags.Int("height", 256), width = flags.Int("width", 512);
  const int repeats = flags.Int("repeats", 3);
  const int input_size = flags.Int("vfm_input_size", 518);
  const auto vfm = depth::model::LoadDepthAnythingV2(flags.String("vfm_weights", ""),
                                                     input_size, device);
  // Both views of one pair, as the pipeline runs them.
  const torch::Tensor images =
      torch::rand({2, 3, height, width}, torch::TensorOptions().device(device));
  double best = std::numeric_limits<double>::infinity();
  for (int repeat = 0; repeat <= repeats; ++repeat) {
    const double ms = TimeMs(device, [&] { vfm->PredictRaw(images); });
    if (repeat > 0) best = std::min(best, ms);
  }
  std::cout << "vfm_input_size=" << input_size << "\nvfm_forward_ms=" << best << "\n";
}

}  // namespace

int main(int argc, char** argv) {
  try {
    const Flags flags(argc, argv);
    const int threads = flags.Int("threads", 2);
    at::set_num_threads(threads);
    const torch::Device device(flags.String("device", "cpu"));
    std::cout << "threads=" << threads << "\ndevice=" << device << "\n";
    torch::NoGradGuard no_grad;
    BenchStereo(flags, device);
    if (!flags.String("vfm_weights", "").empty()) BenchVfm(flags, device);
  } catch (const std::exception& e) {
    std::cerr << "depth_model_bench: " << e.what() << "\n";
    return 1;
  }
  return 0;
}
