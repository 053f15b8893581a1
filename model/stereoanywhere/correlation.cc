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
                                       int64_t levels, int64_t radius) {
  const int64_t samples = 2 * radius + 1;
  torch::Tensor level = volume.reshape(
      {volume.size(0) * volume.size(2) * volume.size(3), 1, volume.size(4)});
  std::vector<torch::Tensor> pooled;
  std::vector<float> offsets, scales, last_columns, first_columns;
  int64_t first_column = 0;
  for (int64_t i = 0; i < levels; ++i) {
    if (i > 0) level = torch::avg_pool1d(level, 2, 2);
    pooled.push_back(level.squeeze(1));
    for (int64_t k = 0; k < samples; ++k) {
      offsets.push_back(static_cast<float>(k - radius));
      scales.push_back(1.0f / static_cast<float>(int64_t{1} << i));
      last_columns.push_back(static_cast<float>(level.size(2) - 1));
      first_columns.push_back(static_cast<float>(first_column));
    }
    first_column += level.size(2);
  }
  levels_ = torch::cat(pooled, 1);
  const auto row = [&volume](const std::vector<float>& values) {
    return torch::tensor(values, volume.options()).view({1, -1});
  };
  offsets_ = row(offsets);
  scales_ = row(scales);
  last_columns_ = row(last_columns);
  first_columns_ = row(first_columns);
}

torch::Tensor CorrelationPyramid::Lookup(const torch::Tensor& x) const {
  const int64_t batch = x.size(0), height = x.size(2), width = x.size(3);
  // Linear interpolation between the two neighbouring columns, each taken as
  // zero outside its level (grid_sample's zero padding).
  const torch::Tensor positions =
      x.reshape({batch * height * width, 1}) * scales_ + offsets_;
  const torch::Tensor lower = torch::floor(positions);
  const torch::Tensor upper_weight = positions - lower;
  const torch::Tensor lower_weight =
      (1 - upper_weight) * ((lower >= 0) & (lower <= last_columns_));
  const torch::Tensor upper_in = (lower >= -1) & (lower < last_columns_);
  const auto column = [this](const torch::Tensor& c) {
    return (torch::minimum(torch::clamp_min(c, 0), last_columns_) + first_columns_)
        .to(torch::kLong);
  };
  const torch::Tensor sampled =
      levels_.gather(1, column(lower)) * lower_weight +
      levels_.gather(1, column(lower + 1)) * (upper_weight * upper_in);
  // B x H x W1 x C viewed as B x C x H x W1 (channels-last strides).
  return sampled.view({batch, height, width, -1}).permute({0, 3, 1, 2});
}

}  // namespace depth::model
