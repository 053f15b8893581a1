// Depth Anything v2 input preparation as Stereo Anywhere does it: a
// "lower bound" resize to multiples of 14 on the float image, then ImageNet
// normalisation.
#ifndef DEPTH_MODEL_DEPTH_ANYTHING_V2_PREPROCESS_H_
#define DEPTH_MODEL_DEPTH_ANYTHING_V2_PREPROCESS_H_

#include <cstdint>

#include <torch/types.h>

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

// rgb01: B x 3 x H x W float in [0, 1] -> B x 3 x size, bicubic
// (align_corners=false, no clamping) and ImageNet mean / std normalised.
torch::Tensor PrepareVfmInput(const torch::Tensor& rgb01, ImageSize size);

}  // namespace depth::model

#endif  // DEPTH_MODEL_DEPTH_ANYTHING_V2_PREPROCESS_H_
