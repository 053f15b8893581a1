#include "proto/wire/depth_from_disparity.h"

#include <cmath>
#include <limits>

namespace depth::wire {
namespace {

constexpr float kNaN = std::numeric_limits<float>::quiet_NaN();

float DepthAt(float d, const DisparityGeometry& g) {
  if (!std::isfinite(d) || d <= 0) return kNaN;
  const double shifted = double(d) + g.doffs;
  return shifted > 0 ? float(g.focal_baseline / shifted) : kNaN;
}

}  // namespace

cv::Mat DepthMap(const cv::Mat& disparity, const DisparityGeometry& geometry) {
  cv::Mat depth(disparity.size(), CV_32FC1);
  for (int y = 0; y < disparity.rows; ++y) {
    const float* d = disparity.ptr<float>(y);
    float* z = depth.ptr<float>(y);
    for (int x = 0; x < disparity.cols; ++x) z[x] = DepthAt(d[x], geometry);
  }
  return depth;
}

cv::Mat PointCloud(const cv::Mat& disparity, const DisparityGeometry& geometry) {
  cv::Mat points(disparity.size(), CV_32FC3);
  const double inv_fx = 1.0 / geometry.fx, inv_fy = 1.0 / geometry.fy;
  for (int y = 0; y < disparity.rows; ++y) {
    const float* d = disparity.ptr<float>(y);
    cv::Vec3f* p = points.ptr<cv::Vec3f>(y);
    const double ry = (y - geometry.cy) * inv_fy;
    for (int x = 0; x < disparity.cols; ++x) {
      const float z = DepthAt(d[x], geometry);
      if (std::isnan(z)) {
        p[x] = cv::Vec3f(kNaN, kNaN, kNaN);
        continue;
      }
      p[x] = cv::Vec3f(float((x - geometry.cx) * inv_fx * z), float(ry * z), z);
    }
  }
  return points;
}

}  // namespace depth::wire
