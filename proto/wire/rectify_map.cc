#include "proto/wire/rectify_map.h"

#include <opencv2/calib3d.hpp>

namespace depth::wire {

LensModel LensModelOf(v1::DistortionModel model) {
  return model == v1::DISTORTION_MODEL_EQUIDISTANT ? LensModel::kFisheye : LensModel::kPinhole;
}

void UndistortRectifyMap(LensModel lens, const cv::Matx33d& k, const cv::Mat& d,
                         const cv::Matx33d& r, const cv::Matx34d& p, cv::Size size, int map1_type,
                         cv::Mat* map1, cv::Mat* map2) {
  if (lens == LensModel::kFisheye) {
    cv::fisheye::initUndistortRectifyMap(cv::Mat(k), d, cv::Mat(r), cv::Mat(p), size, map1_type,
                                         *map1, *map2);
  } else {
    cv::initUndistortRectifyMap(cv::Mat(k), d, cv::Mat(r), cv::Mat(p), size, map1_type, *map1,
                                *map2);
  }
}

}  // namespace depth::wire
