#include "model/depth_anything_v2/preprocess.h"

#include <cmath>
#include <stdexcept>
#include <string>
#include <utility>

#include <torch/nn/functional/upsampling.h>

#include "model/depth_anything_v2/opencv_cubic_resize.h"
#include "model/device_constants.h"

namespace depth::model {

namespace {

constexpr int64_t kMultiple = 14;

// Nearest multiple of 14 of x (ties to even, as numpy's round), or the next
// one up if that falls below min_value.
int64_t ConstrainToMultiple(double x, int64_t min_value) {
  // std::nearbyint in the default rounding mode rounds ties to even.
  auto y = static_cast<int64_t>(std::nearbyint(x / kMultiple)) * kMultiple;
  if (y < min_value) y = static_cast<int64_t>(std::ceil(x / kMultiple)) * kMultiple;
  return y;
}

}  // namespace

ImageSize LowerBoundResizeShape(ImageSize image, ImageSize target) {
  if (image.height <= 0 || image.width <= 0 || target.height <= 0 ||
      target.width <= 0) {
    throw std::invalid_argument("image and target sizes must be positive, got " +
                                std::to_string(image.height) + "x" +
                                std::to_string(image.width) + " and " +
                                std::to_string(target.height) + "x" +
                                std::to_string(target.width));
  }
  if (image.height > image.width) std::swap(target.height, target.width);
  // Same double arithmetic as the reference: one common scale, the larger.
  const double scale_h = static_cast<double>(target.height) / image.height;
  const double scale_w = static_cast<double>(target.width) / image.width;
  const double scale = scale_w > scale_h ? scale_w : scale_h;
  return {ConstrainToMultiple(scale * image.height, target.height),
          ConstrainToMultiple(scale * image.width, target.width)};
}

torch::Tensor PrepareVfmInput(const torch::Tensor& rgb01, ImageSize size,
                              MonoConvention convention) {
  if (rgb01.dim() != 4 || rgb01.size(1) != 3) {
    throw std::invalid_argument("expected B x 3 x H x W RGB, got " +
                                c10::str(rgb01.sizes()));
  }
  namespace F = torch::nn::functional;
  const torch::Tensor resized =
      convention == MonoConvention::kUpstream
          ? ResizeCubicLikeOpenCv(rgb01, size.height, size.width)
          : F::interpolate(rgb01, F::InterpolateFuncOptions()
                                      .size(std::vector<int64_t>{size.height, size.width})
                                      .mode(torch::kBicubic)
                                      .align_corners(false));
  const auto dtype = resized.scalar_type();
  const std::string key = std::string("imagenet_") + c10::toString(dtype);
  const torch::Tensor mean = DeviceConstant(key + "_mean", resized.device(), [&] {
    return torch::tensor({0.485, 0.456, 0.406}, dtype).view({1, 3, 1, 1});
  });
  const torch::Tensor std = DeviceConstant(key + "_std", resized.device(), [&] {
    return torch::tensor({0.229, 0.224, 0.225}, dtype).view({1, 3, 1, 1});
  });
  return ((resized - mean) / std).to(rgb01.scalar_type());
}

}  // namespace depth::model
