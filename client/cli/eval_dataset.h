// The pairs of a stereo benchmark folder and their ground truth, for
// `depthctl eval`. Blocks on file I/O only.
#ifndef DEPTH_CLIENT_CLI_EVAL_DATASET_H_
#define DEPTH_CLIENT_CLI_EVAL_DATASET_H_

#include <string>
#include <vector>

#include <opencv2/core/mat.hpp>

#include "absl/status/statusor.h"

namespace depth::client::cli {

enum class DatasetFormat {
  // Middlebury 2014: DIR/<scene>/im0.png, im1.png, disp0GT.pfm (inf = unknown)
  // and calib.txt (its ndisp bounds the search range when given).
  kMiddlebury,
  // KITTI 2015: DIR/image_2/<id>_10.png, image_3/<id>_10.png and
  // disp_occ_0/<id>_10.png (uint16 disparity x 256, 0 = unknown).
  kKitti,
};

// "middlebury" or "kitti", as --format spells it.
std::string DatasetFormatName(DatasetFormat format);
// The format DatasetFormatName calls `name`; INVALID_ARGUMENT for another name.
absl::StatusOr<DatasetFormat> ParseDatasetFormat(const std::string& name);

struct EvalPair {
  // The scene folder's name (Middlebury) or the frame id (KITTI).
  std::string name;
  std::string left_path;
  std::string right_path;
  std::string gt_path;
  // Middlebury's ndisp; 0 = not known.
  int disparity_levels = 0;
};

// Sorted by name. NOT_FOUND naming the folder when it holds no pair, or the
// first file of a pair that is missing; INVALID_ARGUMENT for a bad calib.txt.
absl::StatusOr<std::vector<EvalPair>> ListDataset(const std::string& dir, DatasetFormat format);

// CV_32FC1 disparity in pixels, 0 where unknown. DATA_LOSS naming a file of
// the wrong kind.
absl::StatusOr<cv::Mat> ReadDatasetGroundTruth(const EvalPair& pair, DatasetFormat format);

}  // namespace depth::client::cli

#endif  // DEPTH_CLIENT_CLI_EVAL_DATASET_H_
