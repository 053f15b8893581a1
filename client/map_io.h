// Files and previews of float maps (disparity, confidence, depth, mono).
// All maps are CV_32FC1. Functions block on file I/O only.
#ifndef DEPTH_CLIENT_MAP_IO_H_
#define DEPTH_CLIENT_MAP_IO_H_

#include <optional>
#include <string>

#include <opencv2/core/mat.hpp>
#include <opencv2/imgproc.hpp>

#include "absl/status/status.h"
#include "absl/status/statusor.h"
#include "proto/wire/map_codec.h"

namespace depth::client {

// Portable float map, grayscale ("Pf"): little-endian, scale -1, rows stored
// bottom to top as the format requires. INVALID_ARGUMENT for a non-CV_32FC1
// map, INTERNAL when the file cannot be written (naming it).
absl::Status WritePfm(const std::string& path, const cv::Mat& map);

// Reads "Pf" files of either byte order. NOT_FOUND naming a missing file,
// DATA_LOSS for a malformed or truncated one, INVALID_ARGUMENT for colour "PF".
absl::StatusOr<cv::Mat> ReadPfm(const std::string& path);

// KITTI's 16-bit PNG: value x scale, 0 = invalid, also for values beyond
// 65535 / scale (wire::QuantizePng16).
absl::Status WritePng16(const std::string& path, const cv::Mat& map,
                        float scale = wire::kDefaultPng16Scale);

// Depth in metres as a 16-bit PNG of whole millimetres (the depth-camera
// convention): 0 = invalid, which also holds depths past 65.535 m rather than
// clamping them to a wrong value. INVALID_ARGUMENT for a non-CV_32FC1 map,
// INTERNAL naming the file.
absl::Status WriteDepthPngMillimetres(const std::string& path, const cv::Mat& depth_m);
// NOT_FOUND naming a missing file, DATA_LOSS when it is not a 16-bit gray PNG.
absl::StatusOr<cv::Mat> ReadPng16(const std::string& path,
                                  float scale = wire::kDefaultPng16Scale);

struct ColorizeOptions {
  int colormap = cv::COLORMAP_TURBO;
  // Range mapped onto the colormap; unset = the min / max of the valid pixels.
  // Fix both for videos so that colours do not flicker between frames.
  std::optional<float> min_value;
  std::optional<float> max_value;
  // Draw values <= 0 black as invalid (disparity, depth); off for mono maps,
  // where 0 is the farthest point. Non-finite values are always black.
  bool nonpositive_invalid = true;
};

// A BGR CV_8UC3 preview, ready for cv::imwrite.
cv::Mat Colorize(const cv::Mat& map, const ColorizeOptions& options = {});

}  // namespace depth::client

#endif  // DEPTH_CLIENT_MAP_IO_H_
