// A request's StereoCalibration: validation against the images it comes with
// (INVALID_ARGUMENT naming the field, e.g. "calibration.left.fx: must be > 0")
// and the rectified frame that disparity, depth and points are expressed in.
// Pure functions, no blocking (stereoRectify takes well under a millisecond).
#ifndef DEPTH_SERVER_CODEC_CALIBRATION_H_
#define DEPTH_SERVER_CODEC_CALIBRATION_H_

#include <opencv2/core/mat.hpp>
#include <opencv2/core/matx.hpp>

#include "absl/status/statusor.h"
#include "depth/v1/depth_service.pb.h"
#include "proto/wire/rectify_map.h"

namespace depth::server {

// Largest |R^T R - I| element accepted for calibration.rotation (files print
// rotations with 6 to 17 digits).
inline constexpr double kRotationTolerance = 1e-4;
// A `rectified` pair's translation may leave the x axis by this fraction of
// |T| in y and in z (KITTI's rectified projections differ by ~0.6%).
inline constexpr double kRectifiedOffAxisTolerance = 0.05;

// Largest fx and fy in pixels (a 0.2 degree field of view over 4096 pixels).
inline constexpr double kMaxFocalPixels = 1e6;
// Largest focal length x baseline, in pixels x the translation's unit (also
// options.focal_baseline's bound): beyond any rig (1e5 px x 10 km in mm), and
// depth = fB / d stays a finite float for every sub-pixel disparity.
inline constexpr double kMaxFocalBaseline = 1e12;

// A validated calibration in OpenCV's types (stereoCalibrate's conventions:
// x_right = rotation * x_left + translation).
struct StereoCameraModel {
  cv::Matx33d k_left, k_right;
  // 1 x N CV_64F: N in {0, 4, 5, 8} for kPinhole, 4 for kFisheye.
  cv::Mat d_left, d_right;
  // Both cameras' (a pair mixing the models is refused).
  wire::LensModel lens = wire::LensModel::kPinhole;
  cv::Matx33d rotation;
  cv::Vec3d translation;
  bool rectified = false;
};

// Checks every field for images of width x height: the calibration's own
// image size when it gives one (both sizes named when they differ), counts,
// finiteness, 0 < fx, fy <= kMaxFocalPixels, fx x |T| <= kMaxFocalBaseline,
// distortion counts that fit the distortion model (UNSPECIFIED: 0/4/5/8,
// PLUMB_BOB: 0/4/5, RATIONAL_POLYNOMIAL: 0/8, EQUIDISTANT: 4, on both cameras
// or neither), an orthonormal right-handed rotation (kRotationTolerance; the
// identity when `rectified`, where it may be empty), a non-zero baseline, and
// a principal point inside the image (a calibration made at another
// resolution is refused rather than silently misapplied, also when it does
// not say its size).
absl::StatusOr<StereoCameraModel> ValidateCalibration(const depth::v1::StereoCalibration& calibration,
                                                      int width, int height);

// The rectified left camera's frame.
struct RectifiedGeometry {
  cv::Matx33d r1, r2;  // rectifying rotations (identity when `rectified`)
  cv::Matx34d p1, p2;  // projections of the rectified cameras
  cv::Matx44d q;       // disparity-to-depth
  int width = 0, height = 0;
  // Rectified left intrinsics.
  double fx = 0, fy = 0, cx = 0, cy = 0;
  // |translation|, in its unit.
  double baseline = 0;
  // Right principal point x minus left's (Middlebury's doffs); 0 after the
  // server's own rectification (CALIB_ZERO_DISPARITY).
  double doffs = 0;
};

// Unrectified: stereoRectify (fisheye::stereoRectify for kFisheye) with alpha
// (balance) 0, the images' size and CALIB_ZERO_DISPARITY. Rectified: the identity rotations and the given
// intrinsics. INVALID_ARGUMENT for "calibration.translation" when the
// baseline is mostly vertical (stereoRectify would make a vertical pair, which
// the engines cannot match) and for "calibration" when the rectified
// projection is degenerate.
absl::StatusOr<RectifiedGeometry> RectifiedGeometryOf(const StereoCameraModel& model, int width,
                                                      int height);

void ToProto(const RectifiedGeometry& geometry, depth::v1::Rectification* out);

}  // namespace depth::server

#endif  // DEPTH_SERVER_CODEC_CALIBRATION_H_
