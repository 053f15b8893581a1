// A progressive JPEG whose last scan is repeated: every repeat makes libjpeg
// pass over all coefficients again, so a small file costs seconds of CPU.
#ifndef DEPTH_TESTS_SUPPORT_JPEG_SCAN_BOMB_H_
#define DEPTH_TESTS_SUPPORT_JPEG_SCAN_BOMB_H_

#include <string>
#include <vector>

#include <opencv2/core.hpp>
#include <opencv2/imgcodecs.hpp>

namespace depth::testing {

inline std::string ProgressiveJpeg(const cv::Mat& image) {
  std::vector<uchar> bytes;
  if (!cv::imencode(".jpg", image, bytes, {cv::IMWRITE_JPEG_PROGRESSIVE, 1})) return "";
  return std::string(bytes.begin(), bytes.end());
}

// `image` as a progressive JPEG with its last scan written `extra_scans` more
// times before EOI. Entropy-coded data stuffs every FF, so the last FF DA is
// the last scan's start.
inline std::string JpegScanBomb(const cv::Mat& image, int extra_scans) {
  std::string jpeg = ProgressiveJpeg(image);
  const size_t last_scan = jpeg.rfind("\xFF\xDA");
  const size_t end = jpeg.rfind("\xFF\xD9");
  if (last_scan == std::string::npos || end == std::string::npos || end < last_scan) return "";
  const std::string scan = jpeg.substr(last_scan, end - last_scan);
  std::string bomb = jpeg.substr(0, end);
  for (int i = 0; i < extra_scans; ++i) bomb += scan;
  return bomb + "\xFF\xD9";
}

}  // namespace depth::testing

#endif  // DEPTH_TESTS_SUPPORT_JPEG_SCAN_BOMB_H_
