#include "client/cli/gt_metrics.h"

#include <cmath>

#include <opencv2/imgcodecs.hpp>

#include "absl/strings/str_cat.h"
#include "client/file_bytes.h"

namespace depth::client::cli {

absl::StatusOr<cv::Mat> ReadGroundTruth(const std::string& path, double scale) {
  absl::StatusOr<std::string> bytes = ReadFileBytes(path);
  if (!bytes.ok()) return bytes.status();
  const cv::Mat stored = cv::imdecode(
      cv::Mat(1, static_cast<int>(bytes->size()), CV_8UC1, bytes->data()),
      cv::IMREAD_ANYDEPTH | cv::IMREAD_GRAYSCALE);
  if (stored.empty() || (stored.depth() != CV_8U && stored.depth() != CV_16U)) {
    return absl::DataLossError(absl::StrCat(path, " is not an 8- or 16-bit ground-truth image"));
  }
  cv::Mat gt;
  stored.convertTo(gt, CV_32FC1, 1.0 / scale);
  return gt;
}

absl::StatusOr<BadPixelMetrics> BadPixels(const cv::Mat& disparity, const cv::Mat& confidence,
                                          const cv::Mat& gt, float threshold,
                                          float confidence_threshold) {
  if (disparity.size() != gt.size() ||
      (!confidence.empty() && confidence.size() != gt.size())) {
    return absl::InvalidArgumentError(absl::StrCat(
        "ground truth is ", gt.cols, "x", gt.rows, " but the disparity is ",
        disparity.cols, "x", disparity.rows));
  }
  int64_t known = 0, bad = 0, confident = 0, confident_bad = 0;
  for (int y = 0; y < gt.rows; ++y) {
    const float* g = gt.ptr<float>(y);
    const float* d = disparity.ptr<float>(y);
    const float* c = confidence.empty() ? nullptr : confidence.ptr<float>(y);
    for (int x = 0; x < gt.cols; ++x) {
      if (g[x] <= 0) continue;
      const bool is_bad = !(d[x] > 0) || std::abs(d[x] - g[x]) > threshold;
      ++known;
      bad += is_bad;
      if (c == nullptr || c[x] >= confidence_threshold) {
        ++confident;
        confident_bad += is_bad;
      }
    }
  }
  BadPixelMetrics m;
  m.gt_pixels = known;
  if (known == 0) return m;
  m.bad_percent = 100.0 * bad / known;
  m.confident_coverage_percent = 100.0 * confident / known;
  m.confident_bad_percent = confident > 0 ? 100.0 * confident_bad / confident : 0.0;
  return m;
}

void DisparityErrors::Add(const DisparityErrors& other) {
  gt_pixels += other.gt_pixels;
  estimated_pixels += other.estimated_pixels;
  abs_error_sum += other.abs_error_sum;
  over_1px += other.over_1px;
  over_2px += other.over_2px;
  over_3px += other.over_3px;
  kitti_outliers += other.kitti_outliers;
}

absl::StatusOr<DisparityErrors> MeasureDisparityErrors(const cv::Mat& disparity,
                                                       const cv::Mat& gt) {
  if (disparity.size() != gt.size()) {
    return absl::InvalidArgumentError(absl::StrCat(
        "ground truth is ", gt.cols, "x", gt.rows, " but the disparity is ", disparity.cols,
        "x", disparity.rows));
  }
  DisparityErrors e;
  for (int y = 0; y < gt.rows; ++y) {
    const float* g = gt.ptr<float>(y);
    const float* d = disparity.ptr<float>(y);
    for (int x = 0; x < gt.cols; ++x) {
      if (!(std::isfinite(g[x]) && g[x] > 0)) continue;
      const bool estimated = std::isfinite(d[x]) && d[x] > 0;
      const double error = std::abs((estimated ? d[x] : 0.0) - g[x]);
      ++e.gt_pixels;
      e.estimated_pixels += estimated;
      e.abs_error_sum += error;
      e.over_1px += error > 1;
      e.over_2px += error > 2;
      e.over_3px += error > 3;
      e.kitti_outliers += error > 3 && error > 0.05 * g[x];
    }
  }
  return e;
}

void MeanDisparityErrors::Add(const DisparityErrors& pair) {
  ++pairs;
  density += pair.Density();
  bad1 += pair.Bad1();
  bad2 += pair.Bad2();
  bad3 += pair.Bad3();
  epe += pair.Epe();
  d1 += pair.D1();
}

MeanDisparityErrors MeanDisparityErrors::Mean() const {
  MeanDisparityErrors mean;
  mean.pairs = pairs;
  if (pairs == 0) return mean;
  mean.density = density / pairs;
  mean.bad1 = bad1 / pairs;
  mean.bad2 = bad2 / pairs;
  mean.bad3 = bad3 / pairs;
  mean.epe = epe / pairs;
  mean.d1 = d1 / pairs;
  return mean;
}

}  // namespace depth::client::cli
