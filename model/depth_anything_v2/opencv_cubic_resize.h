// OpenCV's cv::resize with INTER_CUBIC, reproduced in LibTorch for float
// images (model/ links no OpenCV): Keys' cubic with a = -0.75, source
// coordinate (dst + 0.5) * in / out - 0.5 rounded to float as OpenCV does,
// float tap weights, replicated borders, horizontal pass then vertical, sums in
// double (OpenCV's accumulator for 64-bit images). Upstream Depth Anything v2
// resizes its float64 image this way; tests/model/depth_anything_v2 checks it
// against cv::resize.
#ifndef DEPTH_MODEL_DEPTH_ANYTHING_V2_OPENCV_CUBIC_RESIZE_H_
#define DEPTH_MODEL_DEPTH_ANYTHING_V2_OPENCV_CUBIC_RESIZE_H_

#include <cstdint>

#include <torch/types.h>

namespace depth::model {

// image: B x C x H x W floating point -> B x C x height x width float64.
// Throws std::invalid_argument for other shapes or non-positive sizes.
torch::Tensor ResizeCubicLikeOpenCv(const torch::Tensor& image, int64_t height,
                                    int64_t width);

}  // namespace depth::model

#endif  // DEPTH_MODEL_DEPTH_ANYTHING_V2_OPENCV_CUBIC_RESIZE_H_
