#include "proto/wire/depth_from_disparity.h"

#include <cmath>

namespace depth::wire {

cv::Mat DepthFromDisparity(const cv::Mat& disparity, double focal_baseline) {
  cv::Mat depth = cv::Mat::zeros(disparity.size(), CV_32FC1);
  for (int y = 0; y < disparity.rows; ++y) {
    const float* d = disparity.ptr<float>(y);
    float* z = depth.ptr<float>(y);
    for (int x = 0; x < disparity.cols; ++x) {
      if (std::isfinite(d[x]) && d[x] > 0) z[x] = float(focal_baseline / d[x]);
    }
  }
  return depth;
}

}  // namespace depth::wire
