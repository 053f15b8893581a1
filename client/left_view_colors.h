// The left image in the frame of the server's maps, for colouring point
// clouds: raw pixels remapped into the rectified left camera with the
// response's rectification (wire::UndistortRectifyMap with K1, D1 and its lens
// model, R1, P1, as the server remaps), or the image itself for a rectified pair.
// Not thread-safe: one instance per thread (it keeps the last remap tables).
// Blocks on computation only.
#ifndef DEPTH_CLIENT_LEFT_VIEW_COLORS_H_
#define DEPTH_CLIENT_LEFT_VIEW_COLORS_H_

#include <optional>
#include <string>

#include <opencv2/core/mat.hpp>

#include "absl/status/statusor.h"
#include "depth/v1/depth_service.pb.h"

namespace depth::client {

// An ENCODED, RGB8 or GRAY8 image as cv::imread gives it (BGR CV_8UC3, or
// CV_8UC1 for gray). INVALID_ARGUMENT naming `field` when it does not decode.
absl::StatusOr<cv::Mat> DecodeImageBgr(const v1::Image& image, const std::string& field);

class LeftViewColors {
 public:
  // `calibration` as sent (unset: maps are in the images' own frame).
  explicit LeftViewColors(std::optional<v1::StereoCalibration> calibration);

  // `left` (as DecodeImageBgr gives it) in the maps' frame. The remap tables
  // are built once per rectification and image size. INVALID_ARGUMENT when a
  // raw calibration's response has no rectification, a malformed one
  // (counts), or one of another size than the image.
  absl::StatusOr<cv::Mat> InMapFrame(const cv::Mat& left,
                                     const std::optional<v1::Rectification>& rectification);

 private:
  const std::optional<v1::StereoCalibration> calibration_;
  // The tables of the last rectification seen.
  std::string tables_key_;
  cv::Mat map_x_, map_y_;
};

}  // namespace depth::client

#endif  // DEPTH_CLIENT_LEFT_VIEW_COLORS_H_
