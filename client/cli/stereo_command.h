// `depthctl stereo`: one pair, every output written to a folder.
#ifndef DEPTH_CLIENT_CLI_STEREO_COMMAND_H_
#define DEPTH_CLIENT_CLI_STEREO_COMMAND_H_

#include <optional>
#include <string>

#include "absl/status/status.h"
#include "client/calibration_files.h"
#include "client/client_options.h"
#include "client/messages.h"

namespace depth::client::cli {

struct StereoCommandOptions {
  ClientOptions client;
  // Image files, sent as their encoded bytes.
  std::string left_path;
  std::string right_path;
  std::string out_dir;
  // Optional client mono maps (PFM): both or none.
  std::string mono_left_path;
  std::string mono_right_path;
  // Optional cameras (--calib): sent as call.calibration; depth_mm.png when
  // its unit is metres.
  std::optional<CalibrationFile> calibration;
  // No `call.stereo` outputs = DefaultStereoOutputs(call).
  StereoCallOptions call;
  // Optional Middlebury-style ground truth: disparity = stored / gt_scale.
  std::string gt_path;
  double gt_scale = 1.0;
};

// Prints the summary (then `points=N` with a point cloud, and bad-2 figures
// with a ground truth) on stdout. Errors name the file or server concerned.
absl::Status RunStereo(const StereoCommandOptions& options);

}  // namespace depth::client::cli

#endif  // DEPTH_CLIENT_CLI_STEREO_COMMAND_H_
