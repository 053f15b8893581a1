// Error of a disparity map against a Middlebury-style ground truth.
#ifndef DEPTH_CLIENT_CLI_GT_METRICS_H_
#define DEPTH_CLIENT_CLI_GT_METRICS_H_

#include <cstdint>
#include <string>

#include <opencv2/core/mat.hpp>

#include "absl/status/statusor.h"

namespace depth::client::cli {

// An 8-bit (or 16-bit) ground-truth PNG as CV_32FC1 disparity: stored / scale,
// 0 = unknown. NOT_FOUND naming a missing file, DATA_LOSS for another format.
absl::StatusOr<cv::Mat> ReadGroundTruth(const std::string& path, double scale);

struct BadPixelMetrics {
  // Pixels with known ground truth.
  int64_t gt_pixels = 0;
  // % of them with |d - gt| > threshold; holes (d <= 0) count as bad.
  double bad_percent = 0;
  // The same over the pixels whose confidence >= the confidence threshold...
  double confident_bad_percent = 0;
  // ...which are this % of the known pixels.
  double confident_coverage_percent = 0;
};

// `confidence` may be empty (then the confident figures equal the overall).
// INVALID_ARGUMENT when the sizes differ.
absl::StatusOr<BadPixelMetrics> BadPixels(const cv::Mat& disparity, const cv::Mat& confidence,
                                          const cv::Mat& gt, float threshold = 2.0f,
                                          float confidence_threshold = 0.5f);

}  // namespace depth::client::cli

#endif  // DEPTH_CLIENT_CLI_GT_METRICS_H_
