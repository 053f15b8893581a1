#include "model/stereoanywhere/correlation.h"

#include <cmath>

#include <torch/torch.h>

namespace depth::model {

torch::Tensor RowCorrelation(const torch::Tensor& left, const torch::Tensor& right) {
  const int64_t channels = left.size(1);
  // B x H x W1 x C  @  B x H x C x W2.
  const torch::Tensor corr =
      torch::matmul(left.permute({0, 2, 3, 1}), right.permute({0, 2, 1, 3}));
  return (corr / std::sqrt(static_cast<float>(channels))).unsqueeze(1);
}

CorrelationPyramid::CorrelationPyramid(const torch::Tensor& volume,
                                       int64_t levels, int64_t radius)
    : radius_(radius) {
  torch::Tensor level = volume.reshape(
      {volume.size(0) * volume.size(2) * volume.size(3), 1, 1, volume.size(4)});
  levels_.push_back(level);
  for (int64_t i = 1; i < levels; ++i) {
    level = torch::avg_pool2d(level, {1, 2}, {1, 2});
    levels_.push_back(level);
  }
}

torch::Tensor CorrelationPyramid::Lookup(const torch::Tensor& x) const {
  const int64_t batch = x.size(0), height = x.size(2), width = x.size(3);
  const int64_t samples = 2 * radius_ + 1;
  const torch::Tensor offsets =
      torch::linspace(-radius_, radius_, samples, x.options()).view({1, 1, samples, 1});
  const torch::Tensor centers = x.reshape({batch * height * width, 1, 1, 1});
  std::vector<torch::Tensor> sampled;
  for (size_t i = 0; i < levels_.size(); ++i) {
    const torch::Tensor& level = levels_[i];
    const torch::Tensor positions = offsets + centers / static_cast<double>(1 << i);
    // grid_sample with align_corners on a 1-pixel-high volume: exactly the
    // official sampler, including its coordinate normalisation.
    const torch::Tensor grid = torch::cat(
        {2 * positions / static_cast<double>(level.size(3) - 1) - 1,
         torch::zeros_like(positions)},
        -1);
    sampled.push_back(
        torch::grid_sampler(level, grid, /*bilinear*/ 0, /*zeros*/ 0,
                            /*align_corners=*/true)
            .view({batch, height, width, samples}));
  }
  return torch::cat(sampled, -1).permute({0, 3, 1, 2}).contiguous();
}

}  // namespace depth::model
