#include "model/stereoanywhere/correlation.h"

#include <algorithm>
#include <cmath>
#include <string>
#include <vector>

#include <torch/torch.h>

#include "model/device_constants.h"
#include "model/parallel_chunks.h"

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
  std::vector<int64_t> widths;
  for (int64_t i = 0; i < levels; ++i) {
    if (i > 0) level = torch::avg_pool1d(level, 2, 2);
    pooled.push_back(level.squeeze(1));
    widths.push_back(level.size(2));
  }
  levels_ = torch::cat(pooled, 1);
  // Per sample of each level: its offset, scale, last and first column.
  std::string key = "correlation_lookup:" + std::to_string(radius) + ":" +
                    c10::toString(volume.scalar_type());
  for (const int64_t width : widths) key += ":" + std::to_string(width);
  const torch::Tensor rows = DeviceConstant(key, volume.device(), [&] {
    std::vector<float> values;
    for (const int row : {0, 1, 2, 3}) {
      int64_t first_column = 0;
      for (int64_t i = 0; i < levels; ++i) {
        for (int64_t k = 0; k < samples; ++k) {
          const float value[] = {static_cast<float>(k - radius),
                                 1.0f / static_cast<float>(int64_t{1} << i),
                                 static_cast<float>(widths[i] - 1),
                                 static_cast<float>(first_column)};
          values.push_back(value[row]);
        }
        first_column += widths[i];
      }
    }
    return torch::tensor(values, volume.scalar_type()).view({4, 1, -1});
  });
  offsets_ = rows[0];
  scales_ = rows[1];
  last_columns_ = rows[2];
  first_columns_ = rows[3];
}

torch::Tensor CorrelationPyramid::Lookup(const torch::Tensor& x) const {
  if (x.device().is_cpu() && x.scalar_type() == torch::kFloat &&
      levels_.scalar_type() == torch::kFloat) {
    return LookupOnCpu(x);
  }
  return LookupWithTensorOps(x);
}

torch::Tensor CorrelationPyramid::LookupWithTensorOps(const torch::Tensor& x) const {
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

torch::Tensor CorrelationPyramid::LookupOnCpu(const torch::Tensor& x) const {
  const int64_t batch = x.size(0), height = x.size(2), width = x.size(3);
  const int64_t rows = batch * height * width, channels = offsets_.size(1);
  const int64_t row_stride = levels_.size(1);
  TORCH_CHECK(levels_.size(0) == rows, "CorrelationPyramid: ", rows,
              " matches for a volume of ", levels_.size(0), " rows");
  const torch::Tensor matches = x.contiguous();
  torch::Tensor sampled = torch::empty({rows, channels}, levels_.options());
  const float* const match = matches.data_ptr<float>();
  const float* const volume = levels_.data_ptr<float>();
  const float* const offset = offsets_.data_ptr<float>();
  const float* const scale = scales_.data_ptr<float>();
  const float* const last_column = last_columns_.data_ptr<float>();
  const float* const first_column = first_columns_.data_ptr<float>();
  float* const out = sampled.data_ptr<float>();
  ParallelChunks(rows, [&](int64_t begin, int64_t end) {
    for (int64_t r = begin; r < end; ++r) {
      const float* const row = volume + r * row_stride;
      for (int64_t c = 0; c < channels; ++c) {
        // Each line one tensor operation, rounded to fp32 as it is (this
        // file is compiled without FMA contraction).
        const float scaled = match[r] * scale[c];
        const float position = scaled + offset[c];
        const float lower = std::floor(position);
        const float upper_weight = position - lower;
        const float last = last_column[c];
        const float lower_in = (lower >= 0 && lower <= last) ? 1.0f : 0.0f;
        const float upper_in = (lower >= -1 && lower < last) ? 1.0f : 0.0f;
        const float lower_weight = (1 - upper_weight) * lower_in;
        // Clamped into the level; NaN to its first column.
        const auto column = [&](float at) {
          const float clamped = std::min(at > 0 ? at : 0.0f, last);
          return static_cast<int64_t>(clamped + first_column[c]);
        };
        const float from_lower = row[column(lower)] * lower_weight;
        const float from_upper = row[column(lower + 1)] * (upper_weight * upper_in);
        out[r * channels + c] = from_lower + from_upper;
      }
    }
  });
  // B x H x W1 x C viewed as B x C x H x W1 (channels-last strides).
  return sampled.view({batch, height, width, -1}).permute({0, 3, 1, 2});
}

}  // namespace depth::model
