// Disparity to depth for a rectified pair: the one formula the server's
// OUTPUT_DEPTH and the client's files share.
#ifndef DEPTH_PROTO_WIRE_DEPTH_FROM_DISPARITY_H_
#define DEPTH_PROTO_WIRE_DEPTH_FROM_DISPARITY_H_

#include <opencv2/core/mat.hpp>

namespace depth::wire {

// depth = focal_baseline / disparity (focal length in pixels times the
// baseline, in the baseline's unit); 0 where the disparity is <= 0 or not
// finite. `disparity` is CV_32FC1.
cv::Mat DepthFromDisparity(const cv::Mat& disparity, double focal_baseline);

}  // namespace depth::wire

#endif  // DEPTH_PROTO_WIRE_DEPTH_FROM_DISPARITY_H_
