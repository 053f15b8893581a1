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

// The benchmark figures of a disparity map over the pixels whose ground truth
// is valid (finite and > 0). A pixel without an estimate (disparity <= 0 or
// not finite) counts as disparity 0: holes are errors of the whole true
// disparity, so a sparse map cannot look better than a dense one.
// Accumulates: Add() pools the pixels of several pairs.
struct DisparityErrors {
  int64_t gt_pixels = 0;
  // Of those, the pixels with an estimate.
  int64_t estimated_pixels = 0;
  double abs_error_sum = 0;
  // |d - gt| > 1, 2, 3 px.
  int64_t over_1px = 0;
  int64_t over_2px = 0;
  int64_t over_3px = 0;
  // KITTI's outliers: |d - gt| > 3 px and > 5% of gt.
  int64_t kitti_outliers = 0;

  void Add(const DisparityErrors& other);
  // Percentages of gt_pixels and the mean absolute error (0 without pixels).
  double Bad1() const { return Percent(over_1px); }
  double Bad2() const { return Percent(over_2px); }
  double Bad3() const { return Percent(over_3px); }
  double D1() const { return Percent(kitti_outliers); }
  double Density() const { return Percent(estimated_pixels); }
  double Epe() const { return gt_pixels > 0 ? abs_error_sum / gt_pixels : 0.0; }

 private:
  double Percent(int64_t n) const { return gt_pixels > 0 ? 100.0 * n / gt_pixels : 0.0; }
};

// The figures of several pairs averaged pair by pair (Middlebury's per-image
// mean), beside DisparityErrors::Add's pooling of their pixels.
struct MeanDisparityErrors {
  int pairs = 0;
  double density = 0, bad1 = 0, bad2 = 0, bad3 = 0, epe = 0, d1 = 0;

  void Add(const DisparityErrors& pair);
  // The means (0 without pairs).
  MeanDisparityErrors Mean() const;
};

// Both CV_32FC1; INVALID_ARGUMENT naming both sizes when they differ.
absl::StatusOr<DisparityErrors> MeasureDisparityErrors(const cv::Mat& disparity,
                                                       const cv::Mat& gt);

}  // namespace depth::client::cli

#endif  // DEPTH_CLIENT_CLI_GT_METRICS_H_
