// Depth Anything v2 input preparation: a "lower bound" resize to multiples of
// 14 on the float image, then ImageNet normalisation, in either convention
// (mono_convention.h).
#ifndef DEPTH_MODEL_DEPTH_ANYTHING_V2_PREPROCESS_H_
#define DEPTH_MODEL_DEPTH_ANYTHING_V2_PREPROCESS_H_

#include <cstdint>

#include <torch/types.h>

#include "model/depth_anything_v2/mono_convention.h"

namespace depth::model {

struct ImageSize {
  int64_t height = 0;
  int64_t width = 0;
  bool operator==(const ImageSize& other) const {
    return height == other.height && width == other.width;
  }
};

// The network input size for an image: scaled, keeping the aspect ratio, so
// that it covers target (whose sides are swapped for portrait images), each
// side rounded to the nearest multiple of 14 (ties to even), or up to the next
// one where rounding would fall below the target.
ImageSize LowerBoundResizeShape(ImageSize image, ImageSize target);

// rgb01: B x 3 x H x W float in [0, 1] -> B x 3 x size float, resized
// (kStereoAnywhere: torch bicubic, align_corners=false; kUpstream: OpenCV's
// INTER_CUBIC in float64; no clamping either way) and ImageNet mean / std
// normalised (kUpstream in float64 before the cast, as upstream's numpy code).
torch::Tensor PrepareVfmInput(const torch::Tensor& rgb01, ImageSize size,
                              MonoConvention convention = MonoConvention::kStereoAnywhere);

}  // namespace depth::model

#endif  // DEPTH_MODEL_DEPTH_ANYTHING_V2_PREPROCESS_H_
