// `depthctl calibrate`: stereo calibration from chessboard pairs with OpenCV
// (corners refined to sub-pixel, each camera calibrated, then the pair with
// the intrinsics fixed). Blocks on file I/O and computation.
#ifndef DEPTH_CLIENT_CLI_CALIBRATE_COMMAND_H_
#define DEPTH_CLIENT_CLI_CALIBRATE_COMMAND_H_

#include <string>
#include <vector>

#include <opencv2/core/types.hpp>

#include "absl/status/status.h"
#include "absl/status/statusor.h"
#include "client/calibration_files.h"

namespace depth::client::cli {

struct ChessboardOptions {
  // Inner corners per row and per column (OpenCV's sample board: 9x6).
  cv::Size board{9, 6};
  // Side of one square in metres: the calibration's (and depth's) unit.
  double square_m = 0.025;
};

struct CalibrationView {
  std::string left_path;
  std::string right_path;
  // RMS reprojection errors in pixels of this view: each camera on its own,
  // then each camera in the stereo fit.
  double left_rms_px = 0;
  double right_rms_px = 0;
  double stereo_left_rms_px = 0;
  double stereo_right_rms_px = 0;
};

struct StereoCalibrationReport {
  // K1 D1 K2 D2 R T in metres, the image size and the stereo RMS.
  CalibrationFile file;
  double left_rms_px = 0;
  double right_rms_px = 0;
  double stereo_rms_px = 0;
  std::vector<CalibrationView> views;
  // "left03.jpg / right03.jpg: no chessboard in the right image", per pair left out.
  std::vector<std::string> skipped;
};

// Pairs the sorted paths. INVALID_ARGUMENT when the counts differ, an image
// does not match the first one's size, or fewer than 3 pairs show the whole
// board in both views; NOT_FOUND naming an unreadable image.
absl::StatusOr<StereoCalibrationReport> CalibrateChessboardPairs(
    const std::vector<std::string>& left_paths, const std::vector<std::string>& right_paths,
    const ChessboardOptions& options);

struct CalibrateCommandOptions {
  std::string left_glob;
  std::string right_glob;
  ChessboardOptions chessboard;
  std::string out_path;
};

// Prints one line per skipped pair and per view, then the overall RMS errors
// and the baseline; writes the YAML that --calib reads.
absl::Status RunCalibrate(const CalibrateCommandOptions& options);

}  // namespace depth::client::cli

#endif  // DEPTH_CLIENT_CLI_CALIBRATE_COMMAND_H_
