#include "model/depth_anything_v2/opencv_cubic_resize.h"

#include <algorithm>
#include <cmath>
#include <optional>
#include <stdexcept>
#include <string>
#include <vector>

#include <torch/torch.h>

#include "model/device_constants.h"

namespace depth::model {
namespace {

constexpr int kTaps = 4;

// Source indices (out x 4, clamped: replicated border) and weights along one
// axis of `in` samples resized to `out`.
struct AxisTaps {
  torch::Tensor index;   // int64, out * 4
  torch::Tensor weight;  // float64, out x 4
};

AxisTaps TapsFor(int64_t in, int64_t out) {
  const double scale = static_cast<double>(in) / static_cast<double>(out);
  std::vector<int64_t> index(out * kTaps);
  std::vector<double> weight(out * kTaps);
  for (int64_t d = 0; d < out; ++d) {
    // OpenCV keeps the source position and the weights in float.
    float x = static_cast<float>((static_cast<double>(d) + 0.5) * scale - 0.5);
    const auto start = static_cast<int64_t>(std::floor(x));
    x -= static_cast<float>(start);
    constexpr float a = -0.75f;
    float w[kTaps];
    w[0] = ((a * (x + 1) - 5 * a) * (x + 1) + 8 * a) * (x + 1) - 4 * a;
    w[1] = ((a + 2) * x - (a + 3)) * x * x + 1;
    w[2] = ((a + 2) * (1 - x) - (a + 3)) * (1 - x) * (1 - x) + 1;
    w[3] = 1.f - w[0] - w[1] - w[2];
    for (int k = 0; k < kTaps; ++k) {
      index[d * kTaps + k] = std::clamp<int64_t>(start - 1 + k, 0, in - 1);
      weight[d * kTaps + k] = w[k];
    }
  }
  return {torch::tensor(index, torch::kLong),
          torch::tensor(weight, torch::kDouble).view({out, kTaps})};
}

// Resizes `axis` (2: rows, 3: columns) of a B x C x H x W float64 tensor.
torch::Tensor ResizeAxis(const torch::Tensor& x, int64_t axis, int64_t out) {
  const int64_t in = x.size(axis);
  const std::string key = "cubic_taps:" + std::to_string(in) + ":" + std::to_string(out);
  // Computed at most once here, whichever of the two is not kept yet.
  std::optional<AxisTaps> taps;
  const auto made = [&]() -> const AxisTaps& {
    if (!taps) taps = TapsFor(in, out);
    return *taps;
  };
  const torch::Tensor index =
      DeviceConstant(key + ":index", x.device(), [&] { return made().index; });
  const torch::Tensor weight =
      DeviceConstant(key + ":weight", x.device(), [&] { return made().weight; });
  const torch::Tensor gathered = x.index_select(axis, index);
  std::vector<int64_t> shape = x.sizes().vec();
  shape[axis] = out;
  shape.insert(shape.begin() + axis + 1, kTaps);
  std::vector<int64_t> weight_shape(shape.size(), 1);
  weight_shape[axis] = out;
  weight_shape[axis + 1] = kTaps;
  return (gathered.view(shape) * weight.view(weight_shape))
      .sum(axis + 1);
}

}  // namespace

torch::Tensor ResizeCubicLikeOpenCv(const torch::Tensor& image, int64_t height,
                                    int64_t width) {
  if (!image.defined() || image.dim() != 4 || !image.is_floating_point() ||
      image.size(2) < 1 || image.size(3) < 1 || height < 1 || width < 1) {
    throw std::invalid_argument(
        "ResizeCubicLikeOpenCv: expected a float B x C x H x W image and a positive size, "
        "got " +
        (image.defined() ? c10::str(image.sizes()) : std::string("undefined")) + " -> " +
        std::to_string(height) + " x " + std::to_string(width));
  }
  // Rows are contiguous in W: OpenCV's horizontal pass comes first.
  return ResizeAxis(ResizeAxis(image.to(torch::kDouble), 3, width), 2, height);
}

}  // namespace depth::model
