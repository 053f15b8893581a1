#include "client/left_view_colors.h"

#include <algorithm>
#include <utility>

#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>

#include "absl/strings/str_cat.h"
#include "client/calibration_files.h"
#include "proto/wire/image_codec.h"
#include "proto/wire/rectify_map.h"

namespace depth::client {

absl::StatusOr<cv::Mat> DecodeImageBgr(const v1::Image& image, const std::string& field) {
  if (image.format() == v1::PIXEL_FORMAT_RGB8 || image.format() == v1::PIXEL_FORMAT_GRAY8) {
    absl::StatusOr<cv::Mat> raw = wire::DecodeRawImage(image, field);
    if (!raw.ok() || raw->channels() == 1) return raw;
    cv::Mat bgr;
    cv::cvtColor(*raw, bgr, cv::COLOR_RGB2BGR);
    return bgr;
  }
  const cv::Mat bytes(1, static_cast<int>(image.data().size()), CV_8UC1,
                      const_cast<char*>(image.data().data()));
  cv::Mat decoded = cv::imdecode(bytes, cv::IMREAD_UNCHANGED);
  if (decoded.empty()) return absl::InvalidArgumentError(absl::StrCat(field, ": not a PNG or JPEG image"));
  // 16-bit and alpha images become the 8-bit colours a point cloud holds.
  if (decoded.depth() == CV_16U) decoded.convertTo(decoded, CV_8U, 1.0 / 257);
  if (decoded.channels() == 4) cv::cvtColor(decoded, decoded, cv::COLOR_BGRA2BGR);
  return decoded;
}

LeftViewColors::LeftViewColors(std::optional<v1::StereoCalibration> calibration)
    : calibration_(std::move(calibration)) {}

absl::StatusOr<cv::Mat> LeftViewColors::InMapFrame(
    const cv::Mat& left, const std::optional<v1::Rectification>& rectification) {
  if (!calibration_ || calibration_->rectified()) return left;
  if (!rectification) {
    return absl::InvalidArgumentError(
        "rectification: the server answered a raw calibration without one");
  }
  const v1::Rectification& r = *rectification;
  if (r.r1_size() != 9 || r.p1_size() != 12) {
    return absl::InvalidArgumentError(absl::StrCat("rectification: r1 has ", r.r1_size(),
                                                   " values (9 expected), p1 ", r.p1_size(),
                                                   " (12 expected)"));
  }
  if (static_cast<int>(r.width()) != left.cols || static_cast<int>(r.height()) != left.rows) {
    return absl::InvalidArgumentError(absl::StrCat("rectification: ", r.width(), "x", r.height(),
                                                   " but the left image is ", left.cols, "x",
                                                   left.rows));
  }
  const std::string key = r.SerializeAsString();
  if (key != tables_key_) {
    const CalibrationMatrices m = ToOpenCv(*calibration_);
    cv::Matx33d r1;
    cv::Matx34d p1;
    std::copy(r.r1().begin(), r.r1().end(), r1.val);
    std::copy(r.p1().begin(), r.p1().end(), p1.val);
    wire::UndistortRectifyMap(wire::LensModelOf(calibration_->left().distortion_model()),
                              cv::Matx33d(m.k1), m.d1, r1, p1, left.size(), CV_32FC1, &map_x_,
                              &map_y_);
    tables_key_ = key;
  }
  cv::Mat rectified;
  cv::remap(left, rectified, map_x_, map_y_, cv::INTER_LINEAR, cv::BORDER_CONSTANT);
  return rectified;
}

}  // namespace depth::client
