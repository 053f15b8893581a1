// Writing what a stereo or mono call returned into an output folder.
#ifndef DEPTH_CLIENT_CLI_STEREO_OUTPUTS_H_
#define DEPTH_CLIENT_CLI_STEREO_OUTPUTS_H_

#include <cstdint>
#include <string>
#include <vector>

#include <opencv2/core/mat.hpp>

#include "absl/status/status.h"
#include "client/map_io.h"
#include "client/messages.h"

namespace depth::client::cli {

// Creates `dir` (and parents). INTERNAL naming it on failure.
absl::Status MakeDirectory(const std::string& dir);

// What depthctl stereo and stream ask for unless --outputs says: the image
// and mono maps, depth with focal_baseline or a calibration, and the point
// cloud with a calibration.
std::vector<v1::Output> DefaultStereoOutputs(const StereoCallOptions& call);

// What the geometry files of a result need besides its maps.
struct GeometryFiles {
  // The depth is in metres (calibration_files.h's kMetres): also depth_mm.png.
  bool depth_in_metres = false;
  // The left image in the maps' frame (LeftViewColors::InMapFrame), for the
  // colours of points.ply; needed when the result has a point cloud.
  cv::Mat left_colors;
};

// <dir>/<name>.pfm for every returned one-channel map (disparity, confidence,
// scaled_mono_left/right, mono_left/right, depth, disparity_right,
// stereo_confidence), disparity.png (KITTI uint16 x 256) and
// disparity_color.png when there is a disparity, depth_mm.png (see
// `geometry`) and points.ply (point_cloud_io.h) for a point cloud. Creates
// `dir`. Returns the number of points written (0 without a point cloud).
absl::StatusOr<int64_t> WriteStereoOutputs(const StereoResult& result, const std::string& dir,
                                           const ColorizeOptions& disparity_colors = {},
                                           const GeometryFiles& geometry = {});

// One line: size, engine, iterations, timings, fraction of valid disparities.
std::string StereoSummary(const StereoResult& result);

}  // namespace depth::client::cli

#endif  // DEPTH_CLIENT_CLI_STEREO_OUTPUTS_H_
