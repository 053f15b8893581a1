// Times MonoDepthModel::PredictRaw of the native Depth Anything v2 in fp32 and
// bf16 on a random batch of two images; prints key=value lines with the best
// wall-clock and process CPU times. Not a test: run it by hand. CPU time is
// the steadier of the two on a shared machine.
//
//   depth_vfm_timing WEIGHTS [REPS=3] [THREADS=2] [HEIGHT=375] [WIDTH=750] [INPUT_SIZE=518]
#include <algorithm>
#include <chrono>
#include <cstdio>
#include <ctime>
#include <string>

#include <torch/torch.h>

#include "model/depth_anything_v2/mono_model.h"

namespace {

using depth::model::VfmPrecision;

int IntArg(int argc, char** argv, int index, int fallback) {
  return argc > index ? std::stoi(argv[index]) : fallback;
}

}  // namespace

int main(int argc, char** argv) {
  if (argc < 2) {
    std::fprintf(stderr,
                 "usage: %s WEIGHTS [REPS] [THREADS] [HEIGHT] [WIDTH] [INPUT_SIZE]\n",
                 argv[0]);
    return 2;
  }
  const int reps = IntArg(argc, argv, 2, 3);
  at::set_num_threads(IntArg(argc, argv, 3, 2));
  const int height = IntArg(argc, argv, 4, 375);
  const int width = IntArg(argc, argv, 5, 750);
  const int input_size = IntArg(argc, argv, 6, 518);
  torch::manual_seed(0);
  const torch::Tensor rgb01 = torch::rand({2, 3, height, width});

  for (const char* precision : {"fp32", "bf16"}) {
    const auto vfm = depth::model::LoadDepthAnythingV2(
        argv[1], input_size, torch::kCPU, depth::model::ParseVfmPrecision(precision));
    vfm->PredictRaw(rgb01);  // warm-up
    double wall_ms = 1e30;
    double cpu_ms = 1e30;
    for (int i = 0; i < reps; ++i) {
      const auto wall_start = std::chrono::steady_clock::now();
      const std::clock_t cpu_start = std::clock();
      vfm->PredictRaw(rgb01);
      cpu_ms = std::min(cpu_ms, 1e3 * static_cast<double>(std::clock() - cpu_start) /
                                    CLOCKS_PER_SEC);
      wall_ms = std::min(
          wall_ms, std::chrono::duration<double, std::milli>(
                       std::chrono::steady_clock::now() - wall_start)
                       .count());
    }
    std::printf(
        "native precision=%s threads=%d images=2x%dx%d input_size=%d wall_ms=%.1f "
        "cpu_ms=%.1f\n",
        precision, at::get_num_threads(), height, width, input_size, wall_ms, cpu_ms);
    std::fflush(stdout);
  }
  return 0;
}
