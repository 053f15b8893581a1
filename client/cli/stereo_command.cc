#include "client/cli/stereo_command.h"

#include <cstdio>
#include <optional>

#include "absl/strings/str_format.h"
#include "client/cli/gt_metrics.h"
#include "client/cli/stereo_outputs.h"
#include "client/depth_client.h"
#include "client/left_view_colors.h"
#include "client/map_io.h"

namespace depth::client::cli {
namespace {

absl::StatusOr<StereoFrame> LoadFrame(const StereoCommandOptions& options) {
  absl::StatusOr<StereoFrame> frame =
      StereoFrameFromFiles(options.left_path, options.right_path);
  if (!frame.ok()) return frame.status();
  if (options.mono_left_path.empty() != options.mono_right_path.empty()) {
    return absl::InvalidArgumentError("give both --mono_left and --mono_right, or neither");
  }
  if (!options.mono_left_path.empty()) {
    absl::StatusOr<cv::Mat> mono_left = ReadPfm(options.mono_left_path);
    if (!mono_left.ok()) return mono_left.status();
    absl::StatusOr<cv::Mat> mono_right = ReadPfm(options.mono_right_path);
    if (!mono_right.ok()) return mono_right.status();
    frame->mono_left = *std::move(mono_left);
    frame->mono_right = *std::move(mono_right);
  }
  frame->tag = "stereo";
  return frame;
}

}  // namespace

absl::Status RunStereo(const StereoCommandOptions& options) {
  absl::StatusOr<StereoFrame> frame = LoadFrame(options);
  if (!frame.ok()) return frame.status();
  absl::StatusOr<cv::Mat> gt;
  if (!options.gt_path.empty()) {
    gt = ReadGroundTruth(options.gt_path, options.gt_scale);
    if (!gt.ok()) return gt.status();
  }
  absl::StatusOr<std::unique_ptr<DepthClient>> client = DepthClient::Create(options.client);
  if (!client.ok()) return client.status();
  StereoCallOptions call = options.call;
  // The left view as stored (EXIF ignored): its size picks KITTI's raw or
  // rectified cameras, its pixels colour the point cloud.
  std::optional<cv::Mat> left;
  if (options.calibration) {
    absl::StatusOr<cv::Mat> decoded = DecodeImageBgr(frame->left, options.left_path);
    if (!decoded.ok()) return decoded.status();
    left = *std::move(decoded);
    call.calibration = CalibrationForImages(*options.calibration, left->size());
  }
  if (call.stereo.outputs().empty()) SetOutputs(DefaultStereoOutputs(call), &call.stereo);
  absl::StatusOr<StereoResult> result = (*client)->EstimateStereo(*frame, call);
  if (!result.ok()) return result.status();
  GeometryFiles geometry;
  geometry.depth_in_metres = options.calibration && options.calibration->length_unit == kMetres;
  if (!result->point_cloud.empty()) {
    if (!left) {
      absl::StatusOr<cv::Mat> decoded = DecodeImageBgr(frame->left, options.left_path);
      if (!decoded.ok()) return decoded.status();
      left = *std::move(decoded);
    }
    absl::StatusOr<cv::Mat> colors =
        LeftViewColors(call.calibration).InMapFrame(*left, result->rectification);
    if (!colors.ok()) return colors.status();
    geometry.left_colors = *std::move(colors);
  }
  absl::StatusOr<int64_t> points =
      WriteStereoOutputs(*result, options.out_dir, ColorizeOptions(), geometry);
  if (!points.ok()) return points.status();
  std::printf("%s\n", StereoSummary(*result).c_str());
  if (!result->point_cloud.empty()) std::printf("points=%lld\n", static_cast<long long>(*points));
  if (!options.gt_path.empty()) {
    absl::StatusOr<BadPixelMetrics> m = BadPixels(result->disparity, result->confidence, *gt);
    if (!m.ok()) return m.status();
    std::printf("gt_pixels=%lld bad2=%.2f%% bad2_confident=%.2f%% confident_coverage=%.2f%%\n",
                static_cast<long long>(m->gt_pixels), m->bad_percent,
                m->confident_bad_percent, m->confident_coverage_percent);
  }
  return absl::OkStatus();
}

}  // namespace depth::client::cli
