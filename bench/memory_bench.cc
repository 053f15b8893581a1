// Peak memory of one forward of the real networks beside the engines'
// estimates (server/engines/memory_model.h), one configuration per
// process, printed as key=value lines:
//
//   memory_bench --network=stereoanywhere --weights=PATH --height=H --width=W
//                [--batch=B] [--iters=N] [--precision=fp32|bf16] [--threads=T]
//   memory_bench --network=vfm (--weights=PATH | --vfm_encoder=vits|vitb|vitl)
//                --height=H --width=W [--vfm_input_size=518] [--precision=...]
//   memory_bench --network=sgbm --height=H --width=W
//
// idle_rss_mb is the resident size after loading and building the inputs;
// the kernel's high-water mark (VmHWM) is then reset to it (clear_refs 5) and
// read after the forward: request_peak_mb = peak_rss_mb - idle_rss_mb is what
// the estimate (estimate_mb) predicts. The allocator keeps freed blocks
// (model/host_memory.h), as the server does.
#include <chrono>
#include <functional>
#include <iostream>
#include <stdexcept>
#include <string>

#include <opencv2/core.hpp>
#include <torch/torch.h>

#include "bench/bench_support.h"
#include "model/depth_anything_v2/mono_model.h"
#include "model/cpu_kernels.h"
#include "model/host_memory.h"
#include "model/precision.h"
#include "model/stereoanywhere/stereo_anywhere.h"
#include "server/engines/sgbm_engine.h"
#include "server/engines/memory_model.h"

namespace {

using depth::bench::Flags;

// A "VmRSS" / "VmHWM" reading in MiB; this bench is meaningless without it.
double StatusMiB(const std::string& key) {
  const double mib = depth::bench::ProcStatusMb(key);
  if (mib < 0) throw std::runtime_error("no " + key + " in /proc/self/status");
  return mib;
}

void ResetPeak() {
  if (!depth::bench::ResetPeakRss()) {
    throw std::runtime_error("cannot reset VmHWM through /proc/self/clear_refs");
  }
}

// Runs `forward` between an idle reading and a peak reading; prints both.
void Measure(const std::function<void()>& forward, int64_t estimate_bytes) {
  const double idle = StatusMiB("VmRSS");
  ResetPeak();
  const auto start = std::chrono::steady_clock::now();
  forward();
  const double seconds =
      std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
  const double peak = StatusMiB("VmHWM");
  std::cout << "forward_s=" << seconds << "\nidle_rss_mb=" << idle << "\npeak_rss_mb=" << peak
            << "\nrequest_peak_mb=" << peak - idle
            << "\nestimate_mb=" << double(estimate_bytes) / (1 << 20)
            << "\nestimate_over_measured=" << double(estimate_bytes) / (1 << 20) / (peak - idle)
            << "\n";
}

void BenchStereo(const Flags& flags, int height, int width) {
  const depth::model::Precision precision =
      depth::model::ParsePrecision(flags.String("precision", "fp32"));
  const int batch = flags.Int("batch", 1), iters = flags.Int("iters", 32);
  depth::model::StereoAnywhere net = depth::model::LoadStereoAnywhere(
      flags.String("weights", ""), torch::kCPU, {}, precision);
  torch::manual_seed(0);
  const torch::Tensor ramp =
      torch::linspace(0, 1, width).view({1, 1, 1, width}).expand({batch, 1, height, width});
  const depth::model::StereoInputs inputs{torch::rand({batch, 3, height, width}),
                                          torch::rand({batch, 3, height, width}),
                                          ramp.contiguous(), ramp.flip({3}).contiguous()};
  depth::server::StereoAnywhereMemoryQuery query;
  query.width = width;
  query.height = height;
  query.batch = batch;
  query.vol_downsample = 0;
  std::cout << "network=stereoanywhere\nprecision=" << depth::model::PrecisionName(precision)
            << "\niters=" << iters << "\nbatch=" << batch << "\nvol_downsample=0\n";
  Measure([&] { depth::model::Infer(net, inputs, iters); },
          depth::server::StereoAnywherePeakBytes(query));
}

void BenchVfm(const Flags& flags, int height, int width) {
  const depth::model::Precision precision =
      depth::model::ParsePrecision(flags.String("precision", "fp32"));
  const int input_size = flags.Int("vfm_input_size", 518);
  const std::string weights = flags.String("weights", "");
  const auto vfm =
      weights.empty()
          ? depth::model::WrapDepthAnythingV2(
                depth::model::DepthAnythingV2(
                    depth::model::DepthAnythingV2ConfigFor(flags.String("vfm_encoder", "vits"))),
                input_size, torch::kCPU, precision)
          : depth::model::LoadDepthAnythingV2(weights, input_size, torch::kCPU, precision);
  // Both views of one pair, as the pipeline runs them.
  const torch::Tensor images = torch::rand({2, 3, height, width});
  std::cout << "network=vfm\nvfm_encoder=" << vfm->Encoder() << "\nvfm_input_size=" << input_size
            << "\nprecision=" << depth::model::PrecisionName(precision) << "\n";
  Measure([&] { vfm->PredictRaw(images); },
          depth::server::DepthAnythingV2PeakBytes(vfm->Encoder(), input_size, width, height, 2));
}

void BenchSgbm(int height, int width) {
  auto factory = depth::server::SgbmEngineFactory::Create({});
  if (!factory.ok()) throw std::runtime_error(factory.status().ToString());
  auto engine = (*factory)->CreateInstance();
  if (!engine.ok()) throw std::runtime_error(engine.status().ToString());
  depth::server::StereoInput input;
  input.left_rgb = cv::Mat(height, width, CV_8UC3);
  input.right_rgb = cv::Mat(height, width, CV_8UC3);
  cv::randu(input.left_rgb, 0, 255);
  cv::randu(input.right_rgb, 0, 255);
  const depth::server::StereoInput* batch[] = {&input};
  std::cout << "network=sgbm\nthreads=" << cv::getNumThreads() << "\n";
  Measure(
      [&] {
        auto out = (*engine)->Run(batch);
        if (!out.ok()) throw std::runtime_error(out.status().ToString());
      },
      (*factory)->EstimatePeakBytes(width, height, 1, input).value_or(0));
}

}  // namespace

int main(int argc, char** argv) {
  try {
    const Flags flags(argc, argv);
    if (!depth::model::KeepFreedTensorMemory()) std::cerr << "allocator kept its defaults\n";
    depth::model::PreferAvx512Kernels();  // as depth_server
    torch::set_num_threads(flags.Int("threads", 2));
    const int height = flags.Int("height", 256), width = flags.Int("width", 512);
    std::cout << "height=" << height << "\nwidth=" << width << "\n";
    const std::string network = flags.String("network", "stereoanywhere");
    if (network == "stereoanywhere") {
      BenchStereo(flags, height, width);
    } else if (network == "vfm") {
      BenchVfm(flags, height, width);
    } else if (network == "sgbm") {
      BenchSgbm(height, width);
    } else {
      throw std::invalid_argument("--network: stereoanywhere, vfm or sgbm");
    }
  } catch (const std::exception& e) {
    std::cerr << "memory_bench: " << e.what() << "\n";
    return 1;
  }
  return 0;
}
