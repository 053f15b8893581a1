#include "client/cli/eval_dataset.h"

#include <algorithm>
#include <cmath>
#include <filesystem>
#include <system_error>

#include <opencv2/core.hpp>
#include <opencv2/imgcodecs.hpp>

#include "absl/strings/match.h"
#include "absl/strings/str_cat.h"
#include "client/calibration_files.h"
#include "client/map_io.h"

namespace depth::client::cli {
namespace {

namespace fs = std::filesystem;

// KITTI's ground truth stores disparity x 256.
constexpr float kKittiDisparityScale = 256.0f;

absl::Status RequireFile(const fs::path& path) {
  std::error_code error;
  if (!fs::is_regular_file(path, error)) {
    return absl::NotFoundError(absl::StrCat("missing ", path.string()));
  }
  return absl::OkStatus();
}

absl::StatusOr<std::vector<EvalPair>> ListMiddlebury(const fs::path& dir) {
  std::vector<EvalPair> pairs;
  std::error_code error;
  for (const fs::directory_entry& scene : fs::directory_iterator(dir, error)) {
    if (!scene.is_directory() || !fs::exists(scene.path() / "im0.png")) continue;
    EvalPair pair{scene.path().filename().string(), (scene.path() / "im0.png").string(),
                  (scene.path() / "im1.png").string(), (scene.path() / "disp0GT.pfm").string()};
    if (absl::Status s = RequireFile(pair.right_path); !s.ok()) return s;
    // MiddEval3 names it disp0GT.pfm, the Middlebury 2014 scenes disp0.pfm.
    if (!fs::exists(pair.gt_path)) pair.gt_path = (scene.path() / "disp0.pfm").string();
    if (!fs::exists(pair.gt_path)) {
      return absl::NotFoundError(absl::StrCat("missing ", (scene.path() / "disp0GT.pfm").string(),
                                              " (MiddEval3) or disp0.pfm (Middlebury 2014)"));
    }
    if (fs::exists(scene.path() / "mask0nocc.png")) {
      pair.nocc_path = (scene.path() / "mask0nocc.png").string();
    }
    if (fs::exists(scene.path() / "calib.txt")) {
      absl::StatusOr<CalibrationFile> calib = ReadCalibrationFile((scene.path() / "calib.txt").string());
      if (!calib.ok()) return calib.status();
      pair.disparity_levels = calib->disparity_levels;
    }
    pairs.push_back(std::move(pair));
  }
  if (error) return absl::NotFoundError(absl::StrCat("cannot list ", dir.string(), ": ", error.message()));
  return pairs;
}

absl::StatusOr<std::vector<EvalPair>> ListKitti(const fs::path& dir) {
  std::vector<EvalPair> pairs;
  std::error_code error;
  for (const fs::directory_entry& left : fs::directory_iterator(dir / "image_2", error)) {
    const std::string file = left.path().filename().string();
    // Frame 10 of each sequence is the one with ground truth.
    if (!absl::EndsWith(file, "_10.png")) continue;
    EvalPair pair{file.substr(0, file.size() - 4), left.path().string(),
                  (dir / "image_3" / file).string(), (dir / "disp_occ_0" / file).string()};
    for (const std::string& path : {pair.right_path, pair.gt_path}) {
      if (absl::Status s = RequireFile(path); !s.ok()) return s;
    }
    if (fs::exists(dir / "disp_noc_0" / file)) pair.nocc_path = (dir / "disp_noc_0" / file).string();
    pairs.push_back(std::move(pair));
  }
  if (error) {
    return absl::NotFoundError(
        absl::StrCat("cannot list ", (dir / "image_2").string(), ": ", error.message()));
  }
  return pairs;
}

}  // namespace

std::string DatasetFormatName(DatasetFormat format) {
  return format == DatasetFormat::kMiddlebury ? "middlebury" : "kitti";
}

absl::StatusOr<DatasetFormat> ParseDatasetFormat(const std::string& name) {
  for (DatasetFormat format : {DatasetFormat::kMiddlebury, DatasetFormat::kKitti}) {
    if (name == DatasetFormatName(format)) return format;
  }
  return absl::InvalidArgumentError(
      absl::StrCat("--format must be middlebury or kitti, not '", name, "'"));
}

absl::StatusOr<std::vector<EvalPair>> ListDataset(const std::string& dir, DatasetFormat format) {
  absl::StatusOr<std::vector<EvalPair>> pairs =
      format == DatasetFormat::kMiddlebury ? ListMiddlebury(dir) : ListKitti(dir);
  if (!pairs.ok()) return pairs.status();
  if (pairs->empty()) {
    return absl::NotFoundError(absl::StrCat(
        dir, " holds no ",
        format == DatasetFormat::kMiddlebury ? "<scene>/im0.png (Middlebury 2014)"
                                             : "image_2/<id>_10.png (KITTI 2015)",
        " pair"));
  }
  std::sort(pairs->begin(), pairs->end(),
            [](const EvalPair& a, const EvalPair& b) { return a.name < b.name; });
  return pairs;
}

absl::StatusOr<cv::Mat> ReadDatasetGroundTruth(const EvalPair& pair, DatasetFormat format) {
  if (format == DatasetFormat::kKitti) return ReadPng16(pair.gt_path, kKittiDisparityScale);
  absl::StatusOr<cv::Mat> gt = ReadPfm(pair.gt_path);
  if (!gt.ok()) return gt.status();
  // Middlebury marks unknown disparities with inf.
  for (int y = 0; y < gt->rows; ++y) {
    float* g = gt->ptr<float>(y);
    for (int x = 0; x < gt->cols; ++x) {
      if (!std::isfinite(g[x]) || g[x] < 0) g[x] = 0;
    }
  }
  return gt;
}

absl::StatusOr<cv::Mat> NonOccludedGroundTruth(const EvalPair& pair, DatasetFormat format,
                                               const cv::Mat& gt) {
  if (format == DatasetFormat::kKitti) {
    absl::StatusOr<cv::Mat> noc = ReadPng16(pair.nocc_path, kKittiDisparityScale);
    if (!noc.ok()) return noc.status();
    if (noc->size() != gt.size()) {
      return absl::DataLossError(absl::StrCat(pair.nocc_path, ": ", noc->cols, "x", noc->rows,
                                              ", the ground truth is ", gt.cols, "x", gt.rows));
    }
    return noc;
  }
  const cv::Mat mask = cv::imread(pair.nocc_path, cv::IMREAD_UNCHANGED);
  if (mask.type() != CV_8UC1 || mask.size() != gt.size()) {
    return absl::DataLossError(absl::StrCat(pair.nocc_path, ": not an 8-bit gray mask of the ",
                                            gt.cols, "x", gt.rows, " ground truth"));
  }
  // MiddEval3: 255 not occluded, 128 occluded, 0 unknown.
  cv::Mat nocc = cv::Mat::zeros(gt.size(), CV_32FC1);
  gt.copyTo(nocc, mask == 255);
  return nocc;
}

}  // namespace depth::client::cli
