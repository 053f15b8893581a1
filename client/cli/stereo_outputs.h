// Writing what a stereo or mono call returned into an output folder.
#ifndef DEPTH_CLIENT_CLI_STEREO_OUTPUTS_H_
#define DEPTH_CLIENT_CLI_STEREO_OUTPUTS_H_

#include <string>

#include <opencv2/core/mat.hpp>

#include "absl/status/status.h"
#include "client/map_io.h"
#include "client/messages.h"

namespace depth::client::cli {

// Creates `dir` (and parents). INTERNAL naming it on failure.
absl::Status MakeDirectory(const std::string& dir);

// <dir>/<name>.pfm for every returned map (disparity, confidence,
// scaled_mono_left/right, mono_left/right, depth), disparity.png (KITTI
// uint16 x 256) and disparity_color.png. Creates `dir`.
absl::Status WriteStereoOutputs(const StereoResult& result, const std::string& dir,
                                const ColorizeOptions& disparity_colors = {});

// One line: size, engine, iterations, timings, fraction of valid disparities.
std::string StereoSummary(const StereoResult& result);

}  // namespace depth::client::cli

#endif  // DEPTH_CLIENT_CLI_STEREO_OUTPUTS_H_
