// Metric maps from a rectified disparity: depth and the point cloud in the
// rectified left camera's frame, in the unit of the baseline. The one formula
// the server's outputs and the client's files share. Pure functions.
#ifndef DEPTH_PROTO_WIRE_DEPTH_FROM_DISPARITY_H_
#define DEPTH_PROTO_WIRE_DEPTH_FROM_DISPARITY_H_

#include <opencv2/core/mat.hpp>

namespace depth::wire {

// Z = focal_baseline / (d + doffs); X = (x - cx) Z / fx, Y = (y - cy) Z / fy.
struct DisparityGeometry {
  double focal_baseline = 0;  // fx * |T|
  double doffs = 0;           // right cx - left cx
  // Needed for points only (a focal_baseline alone leaves them 0).
  double fx = 0, fy = 0, cx = 0, cy = 0;

  bool has_intrinsics() const { return fx > 0 && fy > 0; }
};

// CV_32FC1 depth; NaN where the disparity is not finite, <= 0 (invalid) or
// d + doffs <= 0.
cv::Mat DepthMap(const cv::Mat& disparity, const DisparityGeometry& geometry);

// CV_32FC3 X, Y, Z per pixel; NaN (all three) where DepthMap is NaN.
// Requires geometry.has_intrinsics().
cv::Mat PointCloud(const cv::Mat& disparity, const DisparityGeometry& geometry);

}  // namespace depth::wire

#endif  // DEPTH_PROTO_WIRE_DEPTH_FROM_DISPARITY_H_
