// Times the native Depth Anything v2 forward, backbone and DPT head apart, on
// random normalised inputs; prints key=value lines. Not a test: run it by hand
// on an otherwise idle machine.
//
//   depth_vfm_timing WEIGHTS [REPS] [THREADS]
#include <algorithm>
#include <chrono>
#include <cstdint>
#include <cstdio>
#include <string>
#include <vector>

#include <torch/torch.h>

#include "model/checkpoint/checkpoint.h"
#include "model/depth_anything_v2/depth_anything_v2.h"

namespace {

using depth::model::DepthAnythingV2;
using depth::model::DinoVisionTransformerImpl;

template <typename Fn>
double MinMilliseconds(int reps, Fn&& fn) {
  double best = 1e30;
  for (int i = 0; i < reps; ++i) {
    const auto start = std::chrono::steady_clock::now();
    fn();
    const std::chrono::duration<double, std::milli> took =
        std::chrono::steady_clock::now() - start;
    best = std::min(best, took.count());
  }
  return best;
}

void TimeShape(DepthAnythingV2& net, int64_t batch, int64_t height, int64_t width,
               int reps) {
  torch::manual_seed(0);
  const torch::Tensor image = torch::randn({batch, 3, height, width});
  const int64_t grid_h = height / DinoVisionTransformerImpl::kPatchSize;
  const int64_t grid_w = width / DinoVisionTransformerImpl::kPatchSize;
  const std::vector<int64_t>& layers = net->config().intermediate_layers;
  std::vector<torch::Tensor> tokens = net->pretrained->GetIntermediateLayers(image, layers);
  net->depth_head->forward(tokens, grid_h, grid_w);  // warm-up

  const double backbone_ms = MinMilliseconds(
      reps, [&] { tokens = net->pretrained->GetIntermediateLayers(image, layers); });
  const double head_ms =
      MinMilliseconds(reps, [&] { net->depth_head->forward(tokens, grid_h, grid_w); });
  const double forward_ms = MinMilliseconds(reps, [&] { net->forward(image); });
  std::printf("shape=%ldx%ldx%ld backbone_ms=%.1f head_ms=%.1f forward_ms=%.1f\n",
              static_cast<long>(batch), static_cast<long>(height),
              static_cast<long>(width), backbone_ms, head_ms, forward_ms);
  std::fflush(stdout);
}

}  // namespace

int main(int argc, char** argv) {
  if (argc < 2) {
    std::fprintf(stderr, "usage: %s WEIGHTS [REPS] [THREADS]\n", argv[0]);
    return 2;
  }
  const int reps = argc > 2 ? std::stoi(argv[2]) : 3;
  at::set_num_threads(argc > 3 ? std::stoi(argv[3]) : 2);
  std::printf("threads=%d mkldnn=%d\n", at::get_num_threads(),
              static_cast<int>(torch::hasMKLDNN()));

  const depth::model::NamedTensors state_dict = depth::model::ReadCheckpoint(argv[1]);
  DepthAnythingV2 net(depth::model::DepthAnythingV2ConfigFor(
      depth::model::InferDepthAnythingV2Encoder(state_dict)));
  depth::model::LoadStateDict(*net, state_dict);
  net->eval();

  c10::InferenceMode inference;
  TimeShape(net, 2, 518, 1036, reps);
  TimeShape(net, 2, 266, 392, reps);
  return 0;
}
