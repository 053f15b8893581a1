// Masking a disparity by its confidence before the metric maps
// (proto/wire/depth_from_disparity.h) are computed from it.
#ifndef DEPTH_SERVER_CODEC_DISPARITY_GEOMETRY_H_
#define DEPTH_SERVER_CODEC_DISPARITY_GEOMETRY_H_

#include <opencv2/core/mat.hpp>

namespace depth::server {

// Sets the disparity to 0 where `confidence` is below `min_confidence`.
void MaskBelowConfidence(const cv::Mat& confidence, float min_confidence, cv::Mat* disparity);

}  // namespace depth::server

#endif  // DEPTH_SERVER_CODEC_DISPARITY_GEOMETRY_H_
