// The Middlebury Aloe pair with ground truth, as Debian's opencv-doc ships it,
// and the bad-2 error measure.
#ifndef DEPTH_TESTS_SUPPORT_ALOE_H_
#define DEPTH_TESTS_SUPPORT_ALOE_H_

#include <cmath>
#include <filesystem>
#include <string>

#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>

namespace depth::testing {

inline const char kAloeDir[] = "/usr/share/doc/opencv-doc/examples/data";

struct AloePair {
  cv::Mat left_rgb, right_rgb;  // CV_8UC3
  cv::Mat ground_truth;         // CV_8UC1 disparity in pixels, 0 = unknown
};

// False when opencv-doc is not installed.
inline bool LoadAloe(AloePair* pair) {
  const std::filesystem::path dir(kAloeDir);
  cv::Mat l = cv::imread((dir / "aloeL.jpg").string(), cv::IMREAD_COLOR);
  cv::Mat r = cv::imread((dir / "aloeR.jpg").string(), cv::IMREAD_COLOR);
  pair->ground_truth = cv::imread((dir / "aloeGT.png").string(), cv::IMREAD_GRAYSCALE);
  if (l.empty() || r.empty() || pair->ground_truth.empty()) return false;
  cv::cvtColor(l, pair->left_rgb, cv::COLOR_BGR2RGB);
  cv::cvtColor(r, pair->right_rgb, cv::COLOR_BGR2RGB);
  return true;
}

struct Bad2 {
  double all_percent = 0;        // over all ground truth, holes (d <= 0) bad
  double confident_percent = 0;  // where confidence >= 0.5
  double coverage_percent = 0;   // confident share of the ground truth
};

inline Bad2 MeasureBad2(const cv::Mat& disparity, const cv::Mat& confidence,
                        const cv::Mat& ground_truth) {
  long n = 0, bad = 0, confident = 0, confident_bad = 0;
  for (int y = 0; y < ground_truth.rows; ++y) {
    for (int x = 0; x < ground_truth.cols; ++x) {
      const int gt = ground_truth.at<uchar>(y, x);
      if (gt == 0) continue;
      ++n;
      const float d = disparity.at<float>(y, x);
      const bool is_bad = d <= 0 || std::abs(d - float(gt)) > 2.0f;
      bad += is_bad;
      if (confidence.at<float>(y, x) >= 0.5f) {
        ++confident;
        confident_bad += is_bad;
      }
    }
  }
  Bad2 out;
  out.all_percent = 100.0 * bad / std::max(1l, n);
  out.confident_percent = 100.0 * confident_bad / std::max(1l, confident);
  out.coverage_percent = 100.0 * confident / std::max(1l, n);
  return out;
}

}  // namespace depth::testing

#endif  // DEPTH_TESTS_SUPPORT_ALOE_H_
