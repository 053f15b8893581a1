#include "server/service/warm_start.h"

#include <algorithm>
#include <utility>

#include <opencv2/core.hpp>
#include <opencv2/imgproc.hpp>

namespace depth::server {

cv::Mat WarmStart::Thumbnail(const cv::Mat& image) {
  cv::Mat gray, small;
  if (image.channels() == 3) {
    cv::cvtColor(image, gray, cv::COLOR_RGB2GRAY);
  } else {
    image.convertTo(gray, CV_8U, image.depth() == CV_16U ? 1.0 / 257 : 1.0);
  }
  cv::resize(gray, small, cv::Size(std::max(1, image.cols / 8), std::max(1, image.rows / 8)), 0, 0,
             cv::INTER_AREA);
  return small;
}

bool WarmStart::SceneChanged(const cv::Mat& thumbnail) const {
  if (thumbnail_.size() != thumbnail.size()) return true;
  cv::Mat difference;
  cv::absdiff(thumbnail_, thumbnail, difference);
  return cv::mean(difference)[0] > options_.scene_change_gray_levels;
}

cv::Mat WarmStart::StateFor(const cv::Mat& thumbnail, float inference_scale, bool reset) {
  if (reset || disparity_low_.empty() || inference_scale != inference_scale_ ||
      SceneChanged(thumbnail)) {
    disparity_low_.release();
  }
  return disparity_low_;
}

void WarmStart::Remember(cv::Mat disparity_low, float inference_scale, cv::Mat thumbnail) {
  disparity_low_ = std::move(disparity_low);
  inference_scale_ = inference_scale;
  thumbnail_ = std::move(thumbnail);
}

}  // namespace depth::server
