// Calibration validation, the rectified geometry, the shared rectification
// cache and the metric maps.
#include "server/codec/calibration.h"

#include <gtest/gtest.h>

#include <atomic>
#include <cmath>
#include <functional>
#include <string>
#include <thread>
#include <vector>

#include <opencv2/calib3d.hpp>

#include "absl/strings/match.h"
#include "proto/wire/depth_from_disparity.h"
#include "server/codec/disparity_geometry.h"
#include "server/codec/rectifier.h"
#include "tests/server/codec/synthetic_stereo.h"

namespace depth::server {
namespace {

using depth::v1::StereoCalibration;
using testing::RectifiedRig;
using testing::SyntheticRig;

constexpr int kW = 320, kH = 240;

void ExpectRefused(const StereoCalibration& c, const std::string& field) {
  absl::StatusOr<StereoCameraModel> model = ValidateCalibration(c, kW, kH);
  absl::Status s = model.status();
  if (model.ok()) s = RectifiedGeometryOf(*model, kW, kH).status();
  EXPECT_EQ(s.code(), absl::StatusCode::kInvalidArgument) << field << ": " << s;
  EXPECT_TRUE(absl::StartsWith(s.message(), field)) << s << " does not start with " << field;
}

StereoCalibration Modified(const std::function<void(StereoCalibration*)>& change) {
  StereoCalibration c = SyntheticRig().Proto();
  change(&c);
  return c;
}

TEST(ValidateCalibrationTest, AcceptsTheSyntheticRigs) {
  absl::StatusOr<StereoCameraModel> model = ValidateCalibration(SyntheticRig().Proto(), kW, kH);
  ASSERT_TRUE(model.ok()) << model.status();
  EXPECT_FALSE(model->rectified);
  EXPECT_EQ(model->d_left.total(), 5u);
  EXPECT_EQ(model->lens, wire::LensModel::kPinhole);
  StereoCalibration sized = SyntheticRig().Proto();
  sized.set_image_width(kW);
  sized.set_image_height(kH);
  EXPECT_TRUE(ValidateCalibration(sized, kW, kH).ok());
  for (auto m : {depth::v1::DISTORTION_MODEL_PLUMB_BOB, depth::v1::DISTORTION_MODEL_UNSPECIFIED}) {
    sized.mutable_left()->set_distortion_model(m);
    EXPECT_TRUE(ValidateCalibration(sized, kW, kH).ok()) << m;
  }
  absl::StatusOr<StereoCameraModel> fisheye =
      ValidateCalibration(SyntheticRig::Fisheye().Proto(), kW, kH);
  ASSERT_TRUE(fisheye.ok()) << fisheye.status();
  EXPECT_EQ(fisheye->lens, wire::LensModel::kFisheye);
  EXPECT_EQ(fisheye->d_left.total(), 4u);
  absl::StatusOr<StereoCameraModel> rectified = ValidateCalibration(RectifiedRig().Proto(), kW, kH);
  ASSERT_TRUE(rectified.ok()) << rectified.status();
  EXPECT_TRUE(rectified->rectified);
}

TEST(ValidateCalibrationTest, RefusesEveryBadFieldByName) {
  using C = StereoCalibration;
  const double nan = std::nan("");
  ExpectRefused(Modified([](C* c) { c->mutable_left()->set_fx(0); }), "calibration.left.fx: must be > 0");
  ExpectRefused(Modified([](C* c) { c->mutable_right()->set_fy(-3); }), "calibration.right.fy: must be > 0");
  ExpectRefused(Modified([&](C* c) { c->mutable_left()->set_cy(nan); }), "calibration.left.cy: not finite");
  ExpectRefused(Modified([](C* c) { c->clear_left(); }), "calibration.left.fx");
  ExpectRefused(Modified([](C* c) { c->mutable_right()->add_distortion(0.1); }),
                "calibration.right.distortion: 6 values");
  ExpectRefused(Modified([&](C* c) { c->mutable_left()->set_distortion(1, INFINITY); }),
                "calibration.left.distortion[1]: not finite");
  ExpectRefused(Modified([](C* c) { c->mutable_rotation()->RemoveLast(); }),
                "calibration.rotation: 8 values");
  ExpectRefused(Modified([](C* c) { c->clear_rotation(); }), "calibration.rotation: 0 values");
  ExpectRefused(Modified([&](C* c) { c->set_rotation(4, nan); }), "calibration.rotation[4]: not finite");
  // Scaled (not orthonormal) and a reflection (det -1).
  ExpectRefused(Modified([](C* c) { c->set_rotation(0, c->rotation(0) * 1.01); }),
                "calibration.rotation: not a rotation");
  ExpectRefused(Modified([](C* c) {
                  for (int i = 6; i < 9; ++i) c->set_rotation(i, -c->rotation(i));
                }),
                "calibration.rotation: not a rotation");
  ExpectRefused(Modified([](C* c) { c->add_translation(0); }), "calibration.translation: 4 values");
  ExpectRefused(Modified([&](C* c) { c->set_translation(2, nan); }),
                "calibration.translation[2]: not finite");
  ExpectRefused(Modified([](C* c) {
                  for (int i = 0; i < 3; ++i) c->set_translation(i, 0);
                }),
                "calibration.translation: zero baseline");
  // Mostly vertical: stereoRectify would make a vertical pair.
  ExpectRefused(Modified([](C* c) {
                  c->set_translation(0, -0.01);
                  c->set_translation(1, -0.1);
                }),
                "calibration.translation: the baseline is mostly vertical");
  ExpectRefused(Modified([](C* c) { c->set_translation(0, 0.1); }),
                "calibration.translation: the right camera is left");
  // Absurd magnitudes that would answer depth +Inf everywhere.
  ExpectRefused(Modified([](C* c) { c->set_translation(0, -1e200); }),
                "calibration.translation: left.fx x |T| = ");
  ExpectRefused(Modified([](C* c) { c->mutable_left()->set_fx(1e308); }),
                "calibration.left.fx: 1e+308 pixels exceeds 1e+06");
  ExpectRefused(Modified([](C* c) { c->mutable_right()->set_fy(2e6); }), "calibration.right.fy");
  // A calibration of 640x480 images sent with 320x240 ones.
  ExpectRefused(Modified([](C* c) { c->mutable_left()->set_cx(324); }), "calibration.left.cx: 324 is outside");
  ExpectRefused(Modified([](C* c) { c->mutable_right()->set_cy(-1); }), "calibration.right.cy");
  // The calibration's own size against the images'.
  ExpectRefused(Modified([](C* c) {
                  c->set_image_width(640);
                  c->set_image_height(480);
                }),
                "calibration.image_width: the calibration was made at 640x480 but the images "
                "are 320x240");
  ExpectRefused(Modified([](C* c) {
                  c->set_image_width(320);
                  c->set_image_height(180);
                }),
                "calibration.image_height: the calibration was made at 320x180");
  ExpectRefused(Modified([](C* c) { c->set_image_width(320); }),
                "calibration.image_height: 0 with the other 320");
  // Coefficient counts that do not fit the model, and the models themselves.
  ExpectRefused(Modified([](C* c) {
                  c->mutable_left()->set_distortion_model(depth::v1::DISTORTION_MODEL_EQUIDISTANT);
                  c->mutable_right()->set_distortion_model(depth::v1::DISTORTION_MODEL_EQUIDISTANT);
                }),
                "calibration.left.distortion: 5 values for EQUIDISTANT; give 4");
  ExpectRefused(Modified([](C* c) {
                  c->mutable_left()->set_distortion_model(depth::v1::DISTORTION_MODEL_RATIONAL_POLYNOMIAL);
                }),
                "calibration.left.distortion: 5 values for RATIONAL_POLYNOMIAL");
  ExpectRefused(Modified([](C* c) {
                  c->mutable_right()->set_distortion_model(depth::v1::DISTORTION_MODEL_PLUMB_BOB);
                  for (int i = 0; i < 3; ++i) c->mutable_right()->add_distortion(0);
                }),
                "calibration.right.distortion: 8 values for PLUMB_BOB");
  ExpectRefused(Modified([](C* c) {
                  c->mutable_left()->set_distortion_model(depth::v1::DistortionModel(9));
                }),
                "calibration.left.distortion_model: unknown value 9");
  ExpectRefused([] {
    StereoCalibration c = SyntheticRig::Fisheye().Proto();
    c.mutable_right()->set_distortion_model(depth::v1::DISTORTION_MODEL_UNSPECIFIED);
    return c;
  }(), "calibration.right.distortion_model: one camera is EQUIDISTANT");
  // Distortion that folds the view: no usable rectified projection.
  ExpectRefused(Modified([](C* c) {
                  c->mutable_left()->set_distortion(0, 40);
                }),
                "calibration: the rectified projection is degenerate");

  auto rectified = [](const std::function<void(StereoCalibration*)>& change) {
    StereoCalibration c = RectifiedRig().Proto();
    change(&c);
    return c;
  };
  ExpectRefused(rectified([](C* c) { c->mutable_left()->add_distortion(0.1); }),
                "calibration.left.distortion: 1 values");
  ExpectRefused(rectified([](C* c) {
                  for (double v : {0.1, 0.0, 0.0, 0.0}) c->mutable_left()->add_distortion(v);
                }),
                "calibration.left.distortion: must be empty");
  ExpectRefused(rectified([](C* c) { c->set_translation(1, 0.02); }),
                "calibration.translation: a rectified pair's baseline lies along x");
  ExpectRefused(rectified([](C* c) {
                  for (double v : {1.0, 0.0, 0.0, 0.0, 0.9950042, -0.0998334, 0.0, 0.0998334, 0.9950042}) {
                    c->add_rotation(v);
                  }
                }),
                "calibration.rotation: must be the identity");
  ExpectRefused(rectified([](C* c) {
                  c->mutable_left()->set_distortion_model(depth::v1::DISTORTION_MODEL_EQUIDISTANT);
                  for (int i = 0; i < 4; ++i) c->mutable_left()->add_distortion(0);
                }),
                "calibration.left.distortion_model: EQUIDISTANT for a rectified pair");
  ExpectRefused(rectified([](C* c) { c->mutable_right()->set_fx(320); }), "calibration.right.fx");
  ExpectRefused(rectified([](C* c) { c->mutable_right()->set_cy(125); }), "calibration.right.cy");
}

TEST(RectifiedGeometryTest, RectifiedPairKeepsItsIntrinsicsAndDoffs) {
  const RectifiedRig rig;
  absl::StatusOr<StereoCameraModel> model = ValidateCalibration(rig.Proto(), kW, kH);
  ASSERT_TRUE(model.ok());
  absl::StatusOr<RectifiedGeometry> g = RectifiedGeometryOf(*model, kW, kH);
  ASSERT_TRUE(g.ok()) << g.status();
  EXPECT_EQ(g->fx, rig.f);
  EXPECT_EQ(g->cx, rig.cx_left);
  EXPECT_DOUBLE_EQ(g->doffs, rig.cx_right - rig.cx_left);
  EXPECT_DOUBLE_EQ(g->baseline, rig.baseline);
  // Q maps (x, y, d, 1) to Z = f B / (d + doffs).
  const double d = 8;
  const cv::Vec4d p = g->q * cv::Vec4d(100, 50, d, 1);
  EXPECT_NEAR(p[2] / p[3], rig.f * rig.baseline / (d + g->doffs), 1e-9);

  depth::v1::Rectification proto;
  ToProto(*g, &proto);
  EXPECT_EQ(proto.r1_size(), 9);
  EXPECT_EQ(proto.p2_size(), 12);
  EXPECT_EQ(proto.q_size(), 16);
  EXPECT_EQ(proto.width(), uint32_t(kW));
}

// OpenCV's projection and undistortion of the rig's lens model.
void Project(const SyntheticRig& rig, const cv::Vec3d& x, bool left, std::vector<cv::Point2d>* out) {
  const std::vector<cv::Point3d> in{cv::Point3d(x)};
  const cv::Matx33d& k = left ? rig.k_left : rig.k_right;
  const std::vector<double>& d = left ? rig.d_left : rig.d_right;
  if (rig.fisheye()) {
    cv::fisheye::projectPoints(in, *out, cv::Vec3d(), cv::Vec3d(), k, d);
  } else {
    cv::projectPoints(in, cv::Vec3d(), cv::Vec3d(), k, d, *out);
  }
}
void Undistort(const SyntheticRig& rig, const std::vector<cv::Point2d>& raw, bool left,
               const cv::Matx33d& r, const cv::Matx34d& p, std::vector<cv::Point2d>* out) {
  const cv::Matx33d& k = left ? rig.k_left : rig.k_right;
  const std::vector<double>& d = left ? rig.d_left : rig.d_right;
  if (rig.fisheye()) {
    cv::fisheye::undistortPoints(raw, *out, k, d, r, p);
  } else {
    cv::undistortPoints(raw, *out, k, d, r, p);
  }
}

class UnrectifiedRigTest : public ::testing::TestWithParam<bool> {};

TEST_P(UnrectifiedRigTest, PairIsRowAlignedByTheTables) {
  const SyntheticRig rig = GetParam() ? SyntheticRig::Fisheye() : SyntheticRig();
  absl::StatusOr<StereoCameraModel> model = ValidateCalibration(rig.Proto(), kW, kH);
  ASSERT_TRUE(model.ok());
  absl::StatusOr<std::shared_ptr<const RectificationTables>> tables =
      BuildRectificationTables(*model, kW, kH);
  ASSERT_TRUE(tables.ok()) << tables.status();
  const RectifiedGeometry& g = (*tables)->geometry;
  EXPECT_NEAR(g.baseline, cv::norm(rig.translation), 1e-12);
  EXPECT_EQ(g.doffs, 0.0);  // CALIB_ZERO_DISPARITY
  // A 3D point projects to the same rectified row in both views.
  const cv::Matx33d r = rig.Rotation();
  for (const cv::Vec3d& x_left : {cv::Vec3d(0.1, -0.2, 1.5), cv::Vec3d(-0.3, 0.25, 2.0)}) {
    const cv::Vec3d x_right = r * x_left + rig.translation;
    std::vector<cv::Point2d> raw_left, raw_right, rect_left, rect_right;
    Project(rig, x_left, true, &raw_left);
    Project(rig, x_right, false, &raw_right);
    Undistort(rig, raw_left, true, g.r1, g.p1, &rect_left);
    Undistort(rig, raw_right, false, g.r2, g.p2, &rect_right);
    EXPECT_NEAR(rect_left[0].y, rect_right[0].y, 1e-6);
    const double d = rect_left[0].x - rect_right[0].x;
    const double z_rect = (g.r1 * x_left)[2];
    EXPECT_NEAR(g.fx * g.baseline / (d + g.doffs), z_rect, 1e-6);
  }
  // The tables move a raw pixel where undistortPoints says.
  cv::Mat marker = cv::Mat::zeros(kH, kW, CV_32F);
  std::vector<cv::Point2d> raw{{200, 90}}, rect;
  Undistort(rig, raw, true, g.r1, g.p1, &rect);
  cv::circle(marker, cv::Point(200, 90), 2, cv::Scalar(1), cv::FILLED);
  const cv::Mat moved = RectifyView(**tables, StereoView::kLeft, marker);
  cv::Moments m = cv::moments(moved);
  EXPECT_NEAR(m.m10 / m.m00, rect[0].x, 0.2);
  EXPECT_NEAR(m.m01 / m.m00, rect[0].y, 0.2);
}

INSTANTIATE_TEST_SUITE_P(LensModels, UnrectifiedRigTest, ::testing::Values(false, true),
                         [](const ::testing::TestParamInfo<bool>& info) {
                           return info.param ? "Fisheye" : "Pinhole";
                         });

TEST(RectifierTest, TheLensModelIsPartOfTheKey) {
  Rectifier rectifier({});
  SyntheticRig pinhole = SyntheticRig::Fisheye();
  pinhole.distortion_model = depth::v1::DISTORTION_MODEL_UNSPECIFIED;
  absl::StatusOr<StereoCameraModel> a = ValidateCalibration(SyntheticRig::Fisheye().Proto(), kW, kH);
  absl::StatusOr<StereoCameraModel> b = ValidateCalibration(pinhole.Proto(), kW, kH);
  ASSERT_TRUE(a.ok() && b.ok());
  auto fisheye = rectifier.Tables(*a, kW, kH);
  auto misread = rectifier.Tables(*b, kW, kH);
  ASSERT_TRUE(fisheye.ok() && misread.ok()) << fisheye.status() << misread.status();
  EXPECT_NE(fisheye->get(), misread->get());
  EXPECT_EQ(rectifier.size(), 2u);
}

TEST(RectifierTest, BuildsOncePerCalibrationAndSizeAndEvictsTheOldest) {
  std::atomic<int> hits{0}, misses{0}, evictions{0};
  Rectifier::Options options;
  options.max_entries = 2;
  options.on_event = [&](CacheEvent e) {
    (e == CacheEvent::kHit ? hits : e == CacheEvent::kMiss ? misses : evictions)++;
  };
  Rectifier rectifier(options);
  absl::StatusOr<StereoCameraModel> a = ValidateCalibration(SyntheticRig().Proto(), kW, kH);
  SyntheticRig other;
  other.translation[0] = -0.12;
  absl::StatusOr<StereoCameraModel> b = ValidateCalibration(other.Proto(), kW, kH);
  ASSERT_TRUE(a.ok() && b.ok());

  auto first = rectifier.Tables(*a, kW, kH);
  ASSERT_TRUE(first.ok()) << first.status();
  auto again = rectifier.Tables(*a, kW, kH);
  EXPECT_EQ(first->get(), again->get());
  EXPECT_EQ(hits, 1);
  EXPECT_EQ(misses, 1);
  ASSERT_TRUE(rectifier.Tables(*b, kW, kH).ok());
  ASSERT_TRUE(rectifier.Tables(*a, kW, kH / 2 * 2 - 2).ok());  // another size: a third key
  EXPECT_EQ(misses, 3);
  EXPECT_EQ(evictions, 1);
  EXPECT_EQ(rectifier.size(), 2u);
  // The oldest (a at full size) was evicted: built again.
  ASSERT_TRUE(rectifier.Tables(*a, kW, kH).ok());
  EXPECT_EQ(misses, 4);

  // A bad calibration is refused and not cached.
  SyntheticRig vertical;
  vertical.translation = cv::Vec3d(0.0, -0.1, 0.0);
  absl::StatusOr<StereoCameraModel> v = ValidateCalibration(vertical.Proto(), kW, kH);
  ASSERT_TRUE(v.ok());
  EXPECT_EQ(rectifier.Tables(*v, kW, kH).status().code(), absl::StatusCode::kInvalidArgument);
}

TEST(RectifierTest, ByteBudgetKeepsTheNewestTablesEvenAloneAboveIt) {
  int evictions = 0;
  Rectifier::Options options;
  options.on_event = [&](CacheEvent e) { evictions += e == CacheEvent::kEviction; };
  absl::StatusOr<StereoCameraModel> a = ValidateCalibration(SyntheticRig().Proto(), kW, kH);
  SyntheticRig other;
  other.translation[0] = -0.12;
  absl::StatusOr<StereoCameraModel> b = ValidateCalibration(other.Proto(), kW, kH);
  ASSERT_TRUE(a.ok() && b.ok());
  auto tables = BuildRectificationTables(*a, kW, kH);
  ASSERT_TRUE(tables.ok()) << tables.status();
  // Room for one calibration's tables, not for two of the same size.
  options.max_bytes = 2 * (*tables)->bytes() - 1;
  Rectifier rectifier(options);
  ASSERT_TRUE(rectifier.Tables(*a, kW, kH).ok());
  ASSERT_TRUE(rectifier.Tables(*b, kW, kH).ok());
  EXPECT_EQ(evictions, 1);
  EXPECT_EQ(rectifier.size(), 1u);

  options.max_bytes = 1;  // below any tables: the newest stays alone
  Rectifier tiny(options);
  ASSERT_TRUE(tiny.Tables(*a, kW, kH).ok());
  EXPECT_EQ(tiny.size(), 1u);
  EXPECT_EQ(evictions, 1);
  ASSERT_TRUE(tiny.Tables(*b, kW, kH).ok());
  EXPECT_EQ(tiny.size(), 1u);
  EXPECT_EQ(evictions, 2);
}

TEST(RectifierTest, ConcurrentCallersShareOneCopy) {
  Rectifier rectifier({});
  absl::StatusOr<StereoCameraModel> model = ValidateCalibration(SyntheticRig().Proto(), kW, kH);
  ASSERT_TRUE(model.ok());
  std::vector<const RectificationTables*> seen(8);
  std::vector<std::thread> threads;
  for (int i = 0; i < 8; ++i) {
    threads.emplace_back([&, i] {
      for (int k = 0; k < 5; ++k) seen[size_t(i)] = rectifier.Tables(*model, kW, kH)->get();
    });
  }
  for (std::thread& t : threads) t.join();
  for (const RectificationTables* t : seen) EXPECT_EQ(t, seen[0]);
  EXPECT_EQ(rectifier.size(), 1u);
}

TEST(DisparityGeometryTest, DepthAndPointsWithDoffsAndNaNHoles) {
  wire::DisparityGeometry g;
  g.fx = 300;
  g.fy = 310;
  g.cx = 150;
  g.cy = 120;
  g.doffs = 12;
  g.focal_baseline = 300 * 0.1;
  cv::Mat disparity(2, 3, CV_32F, cv::Scalar(8));
  disparity.at<float>(0, 1) = 0;
  disparity.at<float>(1, 2) = -1;
  disparity.at<float>(1, 0) = std::nanf("");
  const cv::Mat depth = wire::DepthMap(disparity, g);
  EXPECT_FLOAT_EQ(depth.at<float>(0, 0), 30.0f / 20.0f);
  EXPECT_TRUE(std::isnan(depth.at<float>(0, 1)));
  EXPECT_TRUE(std::isnan(depth.at<float>(1, 2)));
  EXPECT_TRUE(std::isnan(depth.at<float>(1, 0)));
  const cv::Mat points = wire::PointCloud(disparity, g);
  ASSERT_EQ(points.type(), CV_32FC3);
  const cv::Vec3f p = points.at<cv::Vec3f>(1, 1);
  const float z = 1.5f;
  EXPECT_FLOAT_EQ(p[2], z);
  EXPECT_FLOAT_EQ(p[0], float((1 - 150) * z / 300.0));
  EXPECT_FLOAT_EQ(p[1], float((1 - 120) * z / 310.0));
  EXPECT_TRUE(std::isnan(points.at<cv::Vec3f>(0, 1)[0]));

  cv::Mat confidence(2, 3, CV_32F, cv::Scalar(0.9));
  confidence.at<float>(0, 2) = 0.2f;
  const cv::Mat original = disparity.clone();
  cv::Mat masked = disparity;
  MaskBelowConfidence(confidence, 0.5f, &masked);
  EXPECT_EQ(masked.at<float>(0, 2), 0.0f);
  EXPECT_EQ(masked.at<float>(0, 0), 8.0f);
  EXPECT_EQ(disparity.at<float>(0, 2), 8.0f);  // the engine's map is untouched
}

}  // namespace
}  // namespace depth::server
