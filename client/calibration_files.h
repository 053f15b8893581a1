// Stereo calibrations from and to files, and from OpenCV matrices.
//
// ReadCalibrationFile tells the formats apart by content:
// - OpenCV FileStorage YAML or XML with K1 D1 K2 D2 R T (as cv::FileStorage
//   saves stereoCalibrate's results and `depthctl calibrate` writes them;
//   M1 / M2, the names of OpenCV's stereo_calib sample, stand for K1 / K2):
//   raw cameras that the server rectifies. `distortion_model` (plumb_bob,
//   rational_polynomial, equidistant or fisheye) says how D is read; without
//   it 5 or 8 coefficients are OpenCV's model, and 4 are refused as ambiguous
//   (cv::fisheye writes 4, OpenCV's other calibrations 5 or more).
//   image_width / image_height, or imageSize, give the calibration's size.
// - Middlebury calib.txt (cam0, cam1, doffs, baseline in millimetres, width,
//   height, ndisp): rectified; the baseline is converted to metres.
// - KITTI calib_cam_to_cam.txt (P_rect_02, P_rect_03, S_rect_02): rectified,
//   the baseline from the projections' x translations, in metres.
// Every reader puts the calibration's image size into the message's
// image_width / image_height when the file gives it (the server then refuses
// images of another size).
//   With K_02 D_02 R_02 T_02 S_02 and those of camera 03, also the raw
//   (unrectified) cameras: R = R_03 R_02^T, T = T_03 - R T_02, size S_02.
// ReadCalibrationFiles reads calibrations that come as two files:
// - ROS camera_info YAML of the left and the right camera (image size,
//   camera_matrix, distortion_model, distortion_coefficients,
//   rectification_matrix R1 / R2, projection_matrix P1 / P2): x_right =
//   R x_left + T with R = R2^T R1, T = R2^T (P2[0,3] / P2[0,0], 0, 0), in
//   metres (REP 104); identity R and zero D on both: an already rectified pair.
// - OpenCV's stereo_calib sample: intrinsics.yml (M1 D1 M2 D2), extrinsics.yml
//   (R T).
// Blocks on file I/O only. Errors name the file and the entry: NOT_FOUND for a
// missing file, INVALID_ARGUMENT for an unknown format, a bad entry or one
// that the reader understands only half of (an unknown distortion model, a
// half-given size, a missing raw camera entry).
#ifndef DEPTH_CLIENT_CALIBRATION_FILES_H_
#define DEPTH_CLIENT_CALIBRATION_FILES_H_

#include <optional>
#include <string>

#include <opencv2/core/mat.hpp>

#include "absl/status/status.h"
#include "absl/status/statusor.h"
#include "depth/v1/depth_service.pb.h"

namespace depth::client {

// The length unit known to be metres; depth then also goes to millimetre PNGs.
inline constexpr char kMetres[] = "m";

struct CalibrationFile {
  v1::StereoCalibration calibration;
  // kMetres when the translation is known to be in metres (Middlebury, KITTI,
  // files with `length_unit: m` such as depthctl calibrate's); "" = unknown
  // (e.g. OpenCV's sample, in chessboard squares).
  std::string length_unit;
  // Middlebury's ndisp (a bound on the disparity range); 0 = not given.
  int disparity_levels = 0;
  // depthctl calibrate's overall RMS reprojection error, when given.
  std::optional<double> rms_reprojection_error_px;
  // KITTI's raw cameras (before rectification) beside the rectified
  // `calibration`, when the file has them; see CalibrationForImages.
  std::optional<v1::StereoCalibration> unrectified;
};

absl::StatusOr<CalibrationFile> ReadCalibrationFile(const std::string& path);
absl::StatusOr<CalibrationFile> ReadCalibrationFiles(const std::string& first,
                                                     const std::string& second);
// --calib's value: one file, or two separated by a comma.
absl::StatusOr<CalibrationFile> ReadCalibrationFlag(const std::string& value);

// The calibration of images of `images` size: KITTI's raw cameras when the
// images have their size and not the rectified one's, else `calibration`.
const v1::StereoCalibration& CalibrationForImages(const CalibrationFile& file, cv::Size images);

// What a calibration says besides its matrices.
struct OpenCvCameraModel {
  // Images already row-aligned (no remap on the server).
  bool rectified = false;
  // How both cameras' D is read (UNSPECIFIED: OpenCV's model by count).
  v1::DistortionModel distortion_model = v1::DISTORTION_MODEL_UNSPECIFIED;
  // The size the calibration was made at; 0 x 0 = not given (not checked).
  cv::Size image_size;
};

// OpenCV's K 3x3 and D (a count that fits `model.distortion_model`) per
// camera, R 3x3 and T (3 values) of stereoCalibrate (x_right = R x_left + T),
// any float type, shape or memory layout (a colRange of a larger matrix) of
// the right size. INVALID_ARGUMENT naming the matrix ("K1", "D2", "K1.fx")
// for a wrong size, a non-finite value or fx / fy <= 0.
absl::StatusOr<v1::StereoCalibration> CalibrationFromOpenCv(const cv::Mat& k1, const cv::Mat& d1,
                                                            const cv::Mat& k2, const cv::Mat& d2,
                                                            const cv::Mat& r, const cv::Mat& t,
                                                            const OpenCvCameraModel& model = {});

// A calibration as OpenCV matrices (CV_64F): K 3x3, D 1xN, R 3x3, T 3x1.
struct CalibrationMatrices {
  cv::Mat k1, d1, k2, d2, r, t;
};
CalibrationMatrices ToOpenCv(const v1::StereoCalibration& calibration);

// OpenCV FileStorage YAML that ReadCalibrationFile reads back: K1 D1 K2 D2 R T,
// image_width / image_height, distortion_model, length_unit and rms when set. INTERNAL naming
// the file when it cannot be written.
absl::Status WriteCalibrationYaml(const std::string& path, const CalibrationFile& file);

}  // namespace depth::client

#endif  // DEPTH_CLIENT_CALIBRATION_FILES_H_
