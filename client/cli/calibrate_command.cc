#include "client/cli/calibrate_command.h"

#include <cmath>
#include <cstdio>
#include <filesystem>

#include <opencv2/calib3d.hpp>
#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>

#include "absl/strings/str_cat.h"
#include "absl/strings/str_format.h"
#include "client/cli/frame_source.h"

namespace depth::client::cli {
namespace {

// Fewer views leave the per-camera fit underdetermined in practice.
constexpr int kMinimumPairs = 3;

std::string FileName(const std::string& path) {
  return std::filesystem::path(path).filename().string();
}

// The board's inner corners in its own plane, in metres, row by row as
// findChessboardCorners orders them.
std::vector<cv::Point3f> BoardCorners(const ChessboardOptions& o) {
  std::vector<cv::Point3f> corners;
  for (int row = 0; row < o.board.height; ++row) {
    for (int column = 0; column < o.board.width; ++column) {
      corners.emplace_back(static_cast<float>(column * o.square_m),
                           static_cast<float>(row * o.square_m), 0.0f);
    }
  }
  return corners;
}

// Sub-pixel corners of the whole board, or an empty vector.
std::vector<cv::Point2f> FindCorners(const cv::Mat& gray, const cv::Size& board) {
  std::vector<cv::Point2f> corners;
  if (!cv::findChessboardCorners(gray, board, corners,
                                 cv::CALIB_CB_ADAPTIVE_THRESH | cv::CALIB_CB_NORMALIZE_IMAGE)) {
    return {};
  }
  cv::cornerSubPix(gray, corners, cv::Size(11, 11), cv::Size(-1, -1),
                   cv::TermCriteria(cv::TermCriteria::COUNT + cv::TermCriteria::EPS, 30, 0.01));
  return corners;
}

absl::StatusOr<cv::Mat> ReadGray(const std::string& path) {
  cv::Mat gray = cv::imread(path, cv::IMREAD_GRAYSCALE);
  if (gray.empty()) return absl::NotFoundError(absl::StrCat("cannot read image ", path));
  return gray;
}

}  // namespace

absl::StatusOr<StereoCalibrationReport> CalibrateChessboardPairs(
    const std::vector<std::string>& left_paths, const std::vector<std::string>& right_paths,
    const ChessboardOptions& options) {
  if (left_paths.size() != right_paths.size()) {
    return absl::InvalidArgumentError(absl::StrCat(left_paths.size(), " left images but ",
                                                   right_paths.size(), " right images"));
  }
  if (options.board.width < 2 || options.board.height < 2) {
    return absl::InvalidArgumentError("board: needs at least 2x2 inner corners");
  }
  if (!(options.square_m > 0)) return absl::InvalidArgumentError("square: must be > 0");
  StereoCalibrationReport report;
  std::vector<std::vector<cv::Point2f>> left_corners, right_corners;
  cv::Size size;
  for (size_t i = 0; i < left_paths.size(); ++i) {
    absl::StatusOr<cv::Mat> left = ReadGray(left_paths[i]);
    if (!left.ok()) return left.status();
    absl::StatusOr<cv::Mat> right = ReadGray(right_paths[i]);
    if (!right.ok()) return right.status();
    if (size.empty()) size = left->size();
    for (const auto& [image, path] : {std::pair{&*left, &left_paths[i]}, {&*right, &right_paths[i]}}) {
      if (image->size() != size) {
        return absl::InvalidArgumentError(absl::StrCat(*path, " is ", image->cols, "x", image->rows,
                                                       ", the first image ", size.width, "x",
                                                       size.height));
      }
    }
    std::vector<cv::Point2f> l = FindCorners(*left, options.board);
    std::vector<cv::Point2f> r = l.empty() ? std::vector<cv::Point2f>() : FindCorners(*right, options.board);
    const std::string pair = absl::StrCat(FileName(left_paths[i]), " / ", FileName(right_paths[i]));
    if (l.empty() || r.empty()) {
      report.skipped.push_back(absl::StrCat(pair, ": no ", options.board.width, "x",
                                            options.board.height, " chessboard in the ",
                                            l.empty() ? "left" : "right", " image"));
      continue;
    }
    left_corners.push_back(std::move(l));
    right_corners.push_back(std::move(r));
    report.views.push_back({left_paths[i], right_paths[i]});
  }
  if (static_cast<int>(report.views.size()) < kMinimumPairs) {
    return absl::InvalidArgumentError(absl::StrCat(
        "only ", report.views.size(), " of ", left_paths.size(),
        " pairs show the whole chessboard in both images; at least ", kMinimumPairs, " needed"));
  }
  const std::vector<std::vector<cv::Point3f>> board(report.views.size(), BoardCorners(options));
  cv::Mat k1, d1, k2, d2, deviations_in, deviations_ex, left_errors, right_errors;
  std::vector<cv::Mat> rv, tv;
  report.left_rms_px = cv::calibrateCamera(board, left_corners, size, k1, d1, rv, tv,
                                           deviations_in, deviations_ex, left_errors);
  report.right_rms_px = cv::calibrateCamera(board, right_corners, size, k2, d2, rv, tv,
                                            deviations_in, deviations_ex, right_errors);
  cv::Mat r, t, e, f, stereo_errors;
  report.stereo_rms_px = cv::stereoCalibrate(board, left_corners, right_corners, k1, d1, k2, d2,
                                             size, r, t, e, f, stereo_errors,
                                             cv::CALIB_FIX_INTRINSIC);
  left_errors.convertTo(left_errors, CV_64F);
  right_errors.convertTo(right_errors, CV_64F);
  stereo_errors.convertTo(stereo_errors, CV_64F);
  for (size_t i = 0; i < report.views.size(); ++i) {
    CalibrationView& view = report.views[i];
    view.left_rms_px = left_errors.at<double>(static_cast<int>(i));
    view.right_rms_px = right_errors.at<double>(static_cast<int>(i));
    view.stereo_left_rms_px = stereo_errors.at<double>(static_cast<int>(i), 0);
    view.stereo_right_rms_px = stereo_errors.at<double>(static_cast<int>(i), 1);
  }
  OpenCvCameraModel model;
  model.image_size = size;
  absl::StatusOr<v1::StereoCalibration> calibration =
      CalibrationFromOpenCv(k1, d1, k2, d2, r, t, model);
  if (!calibration.ok()) return calibration.status();
  report.file.calibration = *std::move(calibration);
  report.file.length_unit = kMetres;
  report.file.rms_reprojection_error_px = report.stereo_rms_px;
  return report;
}

absl::Status RunCalibrate(const CalibrateCommandOptions& options) {
  const std::vector<std::string> left = SortedMatches(options.left_glob);
  const std::vector<std::string> right = SortedMatches(options.right_glob);
  if (left.empty()) return absl::NotFoundError(absl::StrCat("no file matches ", options.left_glob));
  if (right.empty()) return absl::NotFoundError(absl::StrCat("no file matches ", options.right_glob));
  absl::StatusOr<StereoCalibrationReport> report =
      CalibrateChessboardPairs(left, right, options.chessboard);
  if (!report.ok()) return report.status();
  for (const std::string& skipped : report->skipped) std::printf("skipped %s\n", skipped.c_str());
  for (const CalibrationView& v : report->views) {
    std::printf("view=%s,%s rms_left_px=%.4f rms_right_px=%.4f rms_stereo_left_px=%.4f "
                "rms_stereo_right_px=%.4f\n",
                FileName(v.left_path).c_str(), FileName(v.right_path).c_str(), v.left_rms_px,
                v.right_rms_px, v.stereo_left_rms_px, v.stereo_right_rms_px);
  }
  const auto& t = report->file.calibration.translation();
  std::printf("pairs=%zu skipped=%zu rms_left_px=%.4f rms_right_px=%.4f rms_stereo_px=%.4f "
              "baseline_m=%.5f size=%ux%u\n",
              report->views.size(), report->skipped.size(), report->left_rms_px,
              report->right_rms_px, report->stereo_rms_px,
              std::sqrt(t[0] * t[0] + t[1] * t[1] + t[2] * t[2]),
              report->file.calibration.image_width(), report->file.calibration.image_height());
  if (absl::Status s = WriteCalibrationYaml(options.out_path, report->file); !s.ok()) return s;
  std::printf("wrote %s\n", options.out_path.c_str());
  return absl::OkStatus();
}

}  // namespace depth::client::cli
