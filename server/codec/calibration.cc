#include "server/codec/calibration.h"

#include <cmath>
#include <string>

#include <opencv2/calib3d.hpp>
#include <opencv2/core.hpp>

#include "absl/status/status.h"
#include "absl/strings/str_cat.h"

namespace depth::server {
namespace {

absl::Status Invalid(absl::string_view field, absl::string_view what) {
  return absl::InvalidArgumentError(absl::StrCat("calibration.", field, ": ", what));
}

// The coefficient counts each distortion model takes, as the message says them.
absl::Status CheckDistortionCount(depth::v1::DistortionModel model, int n,
                                  const std::string& field) {
  switch (model) {
    case depth::v1::DISTORTION_MODEL_UNSPECIFIED:
      if (n == 0 || n == 4 || n == 5 || n == 8) return absl::OkStatus();
      return Invalid(field, absl::StrCat(n, " values; give 0, 4, 5 or 8 (k1 k2 p1 p2 [k3 [k4 k5 k6]])"));
    case depth::v1::DISTORTION_MODEL_PLUMB_BOB:
      if (n == 0 || n == 4 || n == 5) return absl::OkStatus();
      return Invalid(field, absl::StrCat(n, " values for PLUMB_BOB; give 0, 4 or 5 (k1 k2 p1 p2 [k3])"));
    case depth::v1::DISTORTION_MODEL_RATIONAL_POLYNOMIAL:
      if (n == 0 || n == 8) return absl::OkStatus();
      return Invalid(field, absl::StrCat(n, " values for RATIONAL_POLYNOMIAL; give 0 or 8 "
                                            "(k1 k2 p1 p2 k3 k4 k5 k6)"));
    case depth::v1::DISTORTION_MODEL_EQUIDISTANT:
      if (n == 4) return absl::OkStatus();
      return Invalid(field, absl::StrCat(n, " values for EQUIDISTANT; give 4 (k1 k2 k3 k4)"));
    default:
      return Invalid(field, "unknown distortion model");  // checked before
  }
}

absl::Status CheckCamera(const depth::v1::CameraIntrinsics& camera, const std::string& name,
                         int width, int height, bool rectified, cv::Matx33d* k, cv::Mat* d) {
  const struct {
    const char* field;
    double value;
  } values[] = {{"fx", camera.fx()}, {"fy", camera.fy()}, {"cx", camera.cx()}, {"cy", camera.cy()}};
  for (const auto& v : values) {
    if (!std::isfinite(v.value)) return Invalid(absl::StrCat(name, ".", v.field), "not finite");
  }
  if (!(camera.fx() > 0)) return Invalid(absl::StrCat(name, ".fx"), "must be > 0");
  if (!(camera.fy() > 0)) return Invalid(absl::StrCat(name, ".fy"), "must be > 0");
  for (const auto& v : {values[0], values[1]}) {
    if (v.value > kMaxFocalPixels) {
      return Invalid(absl::StrCat(name, ".", v.field),
                     absl::StrCat(v.value, " pixels exceeds ", kMaxFocalPixels));
    }
  }
  if (!(camera.cx() > 0 && camera.cx() < width)) {
    return Invalid(absl::StrCat(name, ".cx"),
                   absl::StrCat(camera.cx(), " is outside the ", width,
                                "-pixel-wide images (a calibration of another resolution?)"));
  }
  if (!(camera.cy() > 0 && camera.cy() < height)) {
    return Invalid(absl::StrCat(name, ".cy"),
                   absl::StrCat(camera.cy(), " is outside the ", height,
                                "-pixel-high images (a calibration of another resolution?)"));
  }
  const int n = camera.distortion_size();
  const std::string distortion = absl::StrCat(name, ".distortion");
  if (!depth::v1::DistortionModel_IsValid(camera.distortion_model())) {
    return Invalid(absl::StrCat(distortion, "_model"),
                   absl::StrCat("unknown value ", camera.distortion_model()));
  }
  // A rectified view has no distortion, and an equidistant lens with zero
  // coefficients still bends rays.
  if (rectified && camera.distortion_model() == depth::v1::DISTORTION_MODEL_EQUIDISTANT) {
    return Invalid(absl::StrCat(distortion, "_model"), "EQUIDISTANT for a rectified pair");
  }
  if (absl::Status s = CheckDistortionCount(camera.distortion_model(), n, distortion); !s.ok()) {
    return s;
  }
  *d = cv::Mat(1, n, CV_64F);
  for (int i = 0; i < n; ++i) {
    const double c = camera.distortion(i);
    if (!std::isfinite(c)) return Invalid(absl::StrCat(distortion, "[", i, "]"), "not finite");
    if (rectified && c != 0) {
      return Invalid(distortion, "must be empty (or zeros) for a rectified pair");
    }
    d->at<double>(i) = c;
  }
  *k = cv::Matx33d(camera.fx(), 0, camera.cx(), 0, camera.fy(), camera.cy(), 0, 0, 1);
  return absl::OkStatus();
}

// The size the calibration was made at against the images'.
absl::Status CheckImageSize(const depth::v1::StereoCalibration& calibration, int width,
                            int height) {
  const uint32_t w = calibration.image_width(), h = calibration.image_height();
  if (w == 0 && h == 0) return absl::OkStatus();
  if (w == 0 || h == 0) {
    return Invalid(w == 0 ? "image_width" : "image_height",
                   absl::StrCat("0 with the other ", w == 0 ? h : w, "; give both or neither"));
  }
  if (w == uint32_t(width) && h == uint32_t(height)) return absl::OkStatus();
  return Invalid(w != uint32_t(width) ? "image_width" : "image_height",
                 absl::StrCat("the calibration was made at ", w, "x", h, " but the images are ",
                              width, "x", height,
                              " (send images of the calibration's size, or scale the calibration)"));
}

}  // namespace

absl::StatusOr<StereoCameraModel> ValidateCalibration(const depth::v1::StereoCalibration& calibration,
                                                      int width, int height) {
  if (absl::Status s = CheckImageSize(calibration, width, height); !s.ok()) return s;
  StereoCameraModel model;
  model.rectified = calibration.rectified();
  if (absl::Status s = CheckCamera(calibration.left(), "left", width, height, model.rectified,
                                   &model.k_left, &model.d_left);
      !s.ok()) {
    return s;
  }
  if (absl::Status s = CheckCamera(calibration.right(), "right", width, height, model.rectified,
                                   &model.k_right, &model.d_right);
      !s.ok()) {
    return s;
  }
  model.lens = wire::LensModelOf(calibration.left().distortion_model());
  if (wire::LensModelOf(calibration.right().distortion_model()) != model.lens) {
    return Invalid("right.distortion_model",
                   "one camera is EQUIDISTANT and the other not; a pair is rectified with one "
                   "lens model");
  }

  const int rotation_values = calibration.rotation_size();
  if (rotation_values == 0 && model.rectified) {
    model.rotation = cv::Matx33d::eye();
  } else if (rotation_values != 9) {
    return Invalid("rotation", absl::StrCat(rotation_values, " values; give 9 (row-major 3x3)",
                                            model.rectified ? " or none" : ""));
  } else {
    for (int i = 0; i < 9; ++i) {
      if (!std::isfinite(calibration.rotation(i))) {
        return Invalid(absl::StrCat("rotation[", i, "]"), "not finite");
      }
      model.rotation.val[i] = calibration.rotation(i);
    }
    const cv::Matx33d error = model.rotation.t() * model.rotation - cv::Matx33d::eye();
    double worst = 0;
    for (double e : error.val) worst = std::max(worst, std::abs(e));
    if (worst > kRotationTolerance || cv::determinant(model.rotation) < 0) {
      return Invalid("rotation",
                     absl::StrCat("not a rotation (|R^T R - I| up to ", worst, ", tolerance ",
                                  kRotationTolerance, "; det ", cv::determinant(model.rotation), ")"));
    }
    if (model.rectified) {
      double off_identity = 0;
      const cv::Matx33d delta = model.rotation - cv::Matx33d::eye();
      for (double e : delta.val) off_identity = std::max(off_identity, std::abs(e));
      if (off_identity > kRotationTolerance) {
        return Invalid("rotation", "must be the identity (or empty) for a rectified pair");
      }
    }
  }

  if (calibration.translation_size() != 3) {
    return Invalid("translation", absl::StrCat(calibration.translation_size(), " values; give 3"));
  }
  for (int i = 0; i < 3; ++i) {
    if (!std::isfinite(calibration.translation(i))) {
      return Invalid(absl::StrCat("translation[", i, "]"), "not finite");
    }
    model.translation[i] = calibration.translation(i);
  }
  const double baseline = cv::norm(model.translation);
  if (!(baseline > 0)) return Invalid("translation", "zero baseline");
  const double focal_baseline = model.k_left(0, 0) * baseline;
  if (!(focal_baseline <= kMaxFocalBaseline)) {
    return Invalid("translation",
                   absl::StrCat("left.fx x |T| = ", focal_baseline, " exceeds ", kMaxFocalBaseline,
                                ": depth would overflow (a unit mix-up?)"));
  }

  if (model.rectified) {
    const cv::Vec3d& t = model.translation;
    if (std::abs(t[1]) > kRectifiedOffAxisTolerance * baseline ||
        std::abs(t[2]) > kRectifiedOffAxisTolerance * baseline) {
      return Invalid("translation",
                     absl::StrCat("a rectified pair's baseline lies along x; y and z may be at most ",
                                  kRectifiedOffAxisTolerance, " of |T|"));
    }
    if (t[0] > 0) {
      return Invalid("translation", "tx > 0: the right camera is left of the left one (swap the views)");
    }
    const depth::v1::CameraIntrinsics &l = calibration.left(), &r = calibration.right();
    // Row-aligned views share the focal length and the principal row.
    if (std::abs(r.fx() - l.fx()) > 1e-2 * l.fx() || std::abs(r.fy() - l.fy()) > 1e-2 * l.fy()) {
      return Invalid("right.fx", "a rectified pair's focal lengths must agree within 1%");
    }
    if (std::abs(r.cy() - l.cy()) > 1.0) {
      return Invalid("right.cy", "a rectified pair's principal rows must agree within 1 pixel");
    }
  }
  return model;
}

absl::StatusOr<RectifiedGeometry> RectifiedGeometryOf(const StereoCameraModel& model, int width,
                                                      int height) {
  RectifiedGeometry g;
  g.width = width;
  g.height = height;
  g.baseline = cv::norm(model.translation);
  if (model.rectified) {
    const cv::Matx33d &kl = model.k_left, &kr = model.k_right;
    g.r1 = g.r2 = cv::Matx33d::eye();
    g.fx = kl(0, 0);
    g.fy = kl(1, 1);
    g.cx = kl(0, 2);
    g.cy = kl(1, 2);
    g.doffs = kr(0, 2) - kl(0, 2);
    g.p1 = cv::Matx34d(g.fx, 0, g.cx, 0, 0, g.fy, g.cy, 0, 0, 0, 1, 0);
    g.p2 = cv::Matx34d(g.fx, 0, kr(0, 2), -g.fx * g.baseline, 0, g.fy, g.cy, 0, 0, 0, 1, 0);
    g.q = cv::Matx44d(1, 0, 0, -g.cx, 0, 1, 0, -g.cy, 0, 0, 0, g.fx, 0, 0, 1.0 / g.baseline,
                      g.doffs / g.baseline);
    return g;
  }

  const cv::Size size(width, height);
  cv::Mat r1, r2, p1, p2, q;
  if (model.lens == wire::LensModel::kFisheye) {
    cv::fisheye::stereoRectify(cv::Mat(model.k_left), model.d_left, cv::Mat(model.k_right),
                               model.d_right, size, cv::Mat(model.rotation),
                               cv::Mat(model.translation), r1, r2, p1, p2, q,
                               cv::CALIB_ZERO_DISPARITY, size, /*balance=*/0);
  } else {
    cv::stereoRectify(cv::Mat(model.k_left), model.d_left, cv::Mat(model.k_right), model.d_right,
                      size, cv::Mat(model.rotation), cv::Mat(model.translation), r1, r2, p1, p2,
                      q, cv::CALIB_ZERO_DISPARITY, /*alpha=*/0, size);
  }
  g.r1 = r1;
  g.r2 = r2;
  g.p1 = p1;
  g.p2 = p2;
  g.q = q;
  // stereoRectify aligns the baseline with whichever of x and y it is closer
  // to; a pair it makes vertical cannot be matched along rows.
  if (std::abs(g.p2(0, 3)) <= std::abs(g.p2(1, 3))) {
    return Invalid("translation",
                   "the baseline is mostly vertical: rectification would make a vertical pair, "
                   "which the engines cannot match (send the views rotated by 90 degrees)");
  }
  if (g.p2(0, 3) > 0) {
    return Invalid("translation",
                   "the right camera is left of the left one after rectification (swap the views)");
  }
  g.fx = g.p1(0, 0);
  g.fy = g.p1(1, 1);
  g.cx = g.p1(0, 2);
  g.cy = g.p1(1, 2);
  g.doffs = g.p2(0, 2) - g.p1(0, 2);
  bool finite = true;
  for (double v : g.q.val) finite = finite && std::isfinite(v);
  // alpha 0 keeps the principal point near the image centre and f within a
  // small factor of the cameras'; anything else means the distortion or
  // rotation folds the view (no usable rectified image).
  const double raw_f = model.k_left(0, 0);
  if (!finite || !(g.fx > raw_f / 4 && g.fx < raw_f * 4) || !(g.cx >= 0 && g.cx <= width) ||
      !(g.cy >= 0 && g.cy <= height)) {
    return absl::InvalidArgumentError(absl::StrCat(
        "calibration: the rectified projection is degenerate (f ", g.fx, ", principal point ",
        g.cx, ", ", g.cy, " for ", width, "x", height,
        " images): check the distortion, rotation and image size"));
  }
  return g;
}

void ToProto(const RectifiedGeometry& g, depth::v1::Rectification* out) {
  out->Clear();
  for (double v : g.r1.val) out->add_r1(v);
  for (double v : g.r2.val) out->add_r2(v);
  for (double v : g.p1.val) out->add_p1(v);
  for (double v : g.p2.val) out->add_p2(v);
  for (double v : g.q.val) out->add_q(v);
  out->set_width(uint32_t(g.width));
  out->set_height(uint32_t(g.height));
}

}  // namespace depth::server
