#include "client/cli/stereo_outputs.h"

#include <filesystem>
#include <system_error>
#include <utility>

#include <opencv2/core.hpp>
#include <opencv2/imgcodecs.hpp>

#include "absl/strings/str_cat.h"
#include "absl/strings/str_format.h"
#include "client/point_cloud_io.h"

namespace depth::client::cli {

absl::Status MakeDirectory(const std::string& dir) {
  std::error_code error;
  std::filesystem::create_directories(dir, error);
  if (error) {
    return absl::InternalError(absl::StrCat("cannot create folder ", dir, ": ", error.message()));
  }
  return absl::OkStatus();
}

std::vector<v1::Output> DefaultStereoOutputs(const StereoCallOptions& call) {
  std::vector<v1::Output> outputs = AllStereoOutputs();
  if (call.stereo.focal_baseline() > 0 || call.calibration) outputs.push_back(v1::OUTPUT_DEPTH);
  if (call.calibration) outputs.push_back(v1::OUTPUT_POINT_CLOUD);
  return outputs;
}

absl::StatusOr<int64_t> WriteStereoOutputs(const StereoResult& result, const std::string& dir,
                                           const ColorizeOptions& disparity_colors,
                                           const GeometryFiles& geometry) {
  if (absl::Status s = MakeDirectory(dir); !s.ok()) return s;
  const std::pair<const char*, const cv::Mat*> maps[] = {
      {"disparity", &result.disparity},
      {"confidence", &result.confidence},
      {"scaled_mono_left", &result.scaled_mono_left},
      {"scaled_mono_right", &result.scaled_mono_right},
      {"mono_left", &result.mono_left},
      {"mono_right", &result.mono_right},
      {"depth", &result.depth},
      {"disparity_right", &result.disparity_right},
      {"stereo_confidence", &result.stereo_confidence},
  };
  for (const auto& [name, map] : maps) {
    if (map->empty()) continue;
    if (absl::Status s = WritePfm(absl::StrCat(dir, "/", name, ".pfm"), *map); !s.ok()) return s;
  }
  if (!result.depth.empty() && geometry.depth_in_metres) {
    if (absl::Status s = WriteDepthPngMillimetres(dir + "/depth_mm.png", result.depth); !s.ok()) {
      return s;
    }
  }
  int64_t points = 0;
  if (!result.point_cloud.empty()) {
    absl::StatusOr<int64_t> written =
        WritePointCloudPly(dir + "/points.ply", result.point_cloud, geometry.left_colors);
    if (!written.ok()) return written.status();
    points = *written;
  }
  if (result.disparity.empty()) return points;
  if (absl::Status s = WritePng16(dir + "/disparity.png", result.disparity); !s.ok()) return s;
  const std::string color_path = dir + "/disparity_color.png";
  if (!cv::imwrite(color_path, Colorize(result.disparity, disparity_colors))) {
    return absl::InternalError(absl::StrCat("cannot write ", color_path));
  }
  return points;
}

std::string StereoSummary(const StereoResult& result) {
  const v1::StereoResponse& r = result.response;
  const cv::Mat& d = result.disparity;
  const double valid =
      d.empty() ? 0.0 : static_cast<double>(cv::countNonZero(d > 0)) / d.total();
  return absl::StrFormat(
      "size=%dx%d engine=%s vfm=%s iterations=%u decode_ms=%.1f queue_ms=%.1f vfm_ms=%.1f "
      "stereo_ms=%.1f encode_ms=%.1f total_ms=%.1f valid=%.4f",
      d.cols, d.rows, r.stereo_model().engine(),
      r.vfm_model().engine().empty() ? "none" : r.vfm_model().engine(), r.iterations_run(),
      r.timings().decode_ms(), r.timings().queue_ms(), r.timings().vfm_ms(),
      r.timings().stereo_ms(), r.timings().encode_ms(), r.timings().total_ms(), valid);
}

}  // namespace depth::client::cli
