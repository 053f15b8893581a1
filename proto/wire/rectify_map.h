// The remap tables that take one raw camera into a rectified frame, for both
// lens models the API's DistortionModel names. The server remaps raw views
// with them and the client colours point clouds with the same tables, so the
// two agree pixel for pixel. Pure functions; no blocking.
#ifndef DEPTH_PROTO_WIRE_RECTIFY_MAP_H_
#define DEPTH_PROTO_WIRE_RECTIFY_MAP_H_

#include <opencv2/core/mat.hpp>
#include <opencv2/core/matx.hpp>

#include "depth/v1/depth_service.pb.h"

namespace depth::wire {

// OpenCV's pinhole model (k1 k2 p1 p2 [k3 [k4 k5 k6]], cv::) or its fisheye
// model (k1 k2 k3 k4, cv::fisheye::).
enum class LensModel { kPinhole, kFisheye };

// EQUIDISTANT is the fisheye; every other value is OpenCV's pinhole model.
LensModel LensModelOf(v1::DistortionModel model);

// initUndistortRectifyMap of the lens model: `d` (1 x N CV_64F, N = 4 for
// kFisheye), the rectifying rotation `r` and the rectified projection `p`,
// tables of `size` in `map1_type` (CV_16SC2 or CV_32FC1).
void UndistortRectifyMap(LensModel lens, const cv::Matx33d& k, const cv::Mat& d,
                         const cv::Matx33d& r, const cv::Matx34d& p, cv::Size size, int map1_type,
                         cv::Mat* map1, cv::Mat* map2);

}  // namespace depth::wire

#endif  // DEPTH_PROTO_WIRE_RECTIFY_MAP_H_
