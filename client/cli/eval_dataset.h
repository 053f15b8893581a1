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
  // Middlebury: DIR/<scene>/im0.png, im1.png, the ground truth disp0GT.pfm
  // (MiddEval3) or disp0.pfm (the Middlebury 2014 scenes), inf = unknown,
  // MiddEval3's mask0nocc.png (255 = not occluded) when present, and calib.txt
  // (its ndisp bounds the search range when given).
  kMiddlebury,
  // KITTI 2015: DIR/image_2/<id>_10.png, image_3/<id>_10.png,
  // disp_occ_0/<id>_10.png (uint16 disparity x 256, 0 = unknown) and, when
  // present, disp_noc_0/<id>_10.png (the non-occluded pixels only).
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
  // mask0nocc.png (Middlebury) or disp_noc_0's file (KITTI); "" = none.
  std::string nocc_path;
  // Middlebury's ndisp; 0 = not known.
  int disparity_levels = 0;
};

// Sorted by name. NOT_FOUND naming the folder when it holds no pair, or the
// first file of a pair that is missing; INVALID_ARGUMENT for a bad calib.txt.
absl::StatusOr<std::vector<EvalPair>> ListDataset(const std::string& dir, DatasetFormat format);

// CV_32FC1 disparity in pixels, 0 where unknown. DATA_LOSS naming a file of
// the wrong kind.
absl::StatusOr<cv::Mat> ReadDatasetGroundTruth(const EvalPair& pair, DatasetFormat format);

// `gt` (ReadDatasetGroundTruth's) on the non-occluded pixels only, 0 elsewhere;
// the pair must have a nocc_path. DATA_LOSS naming a file of the wrong kind
// or size.
absl::StatusOr<cv::Mat> NonOccludedGroundTruth(const EvalPair& pair, DatasetFormat format,
                                               const cv::Mat& gt);

}  // namespace depth::client::cli

#endif  // DEPTH_CLIENT_CLI_EVAL_DATASET_H_
