// Calibrated pairs end to end over loopback gRPC against an in-process SGBM
// server: rectification, metric depth and point clouds on OpenCV's real
// chessboard pairs and on synthetic planes of known depth, the shared
// rectification cache, gray pairs, and refusals.
#include <gtest/gtest.h>

#include <grpcpp/grpcpp.h>

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <fstream>
#include <vector>

#include <opencv2/calib3d.hpp>
#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>

#include "absl/strings/match.h"
#include "absl/strings/str_cat.h"
#include "depth/v1/depth_service.grpc.pb.h"
#include "proto/wire/map_codec.h"
#include "server/app/depth_server.h"
#include "tests/server/codec/synthetic_stereo.h"
#include "tests/server/fake_engines.h"
#include "tests/server/test_engines.h"

namespace depth::server {
namespace {

using depth::v1::StereoRequest;
using depth::v1::StereoResponse;

constexpr char kChessboardDir[] = "/usr/share/doc/opencv-doc/examples/data";

void SetRaw(const cv::Mat& image, depth::v1::Image* out) {
  const bool gray = image.channels() == 1;
  out->set_format(gray ? depth::v1::PIXEL_FORMAT_GRAY8 : depth::v1::PIXEL_FORMAT_RGB8);
  out->set_width(uint32_t(image.cols));
  out->set_height(uint32_t(image.rows));
  const cv::Mat packed = image.isContinuous() ? image : image.clone();
  out->set_data(reinterpret_cast<const char*>(packed.data), packed.total() * packed.elemSize());
}

cv::Mat Decoded(const depth::v1::Map& map) {
  absl::StatusOr<cv::Mat> m = wire::DecodeMap(map);
  EXPECT_TRUE(m.ok()) << m.status();
  return m.ok() ? *m : cv::Mat();
}

cv::Matx33d Matx33(const google::protobuf::RepeatedField<double>& v) {
  cv::Matx33d m;
  for (int i = 0; i < 9; ++i) m.val[i] = v.Get(i);
  return m;
}
cv::Matx34d Matx34(const google::protobuf::RepeatedField<double>& v) {
  cv::Matx34d m;
  for (int i = 0; i < 12; ++i) m.val[i] = v.Get(i);
  return m;
}

class GeometryServiceTest : public ::testing::Test {
 protected:
  void SetUp() override {
    DepthServerOptions options;
    options.host = "127.0.0.1";
    options.port = 0;
    options.metrics_port = 0;
    options.build_engines = testing::BuildWith([this](const EngineContext& context) {
      PipelineEngines engines;
      engines.stereo = testing::Sgbm(context);
      engines.vfm = std::make_unique<testing::FakeMonoFactory>(&mono_log_);
      return engines;
    });
    auto server = DepthServer::Start(std::move(options));
    ASSERT_TRUE(server.ok()) << server.status();
    server_ = std::move(*server);
    stub_ = depth::v1::DepthService::NewStub(grpc::CreateChannel(
        absl::StrCat("127.0.0.1:", server_->port()), grpc::InsecureChannelCredentials()));
  }

  grpc::Status Stereo(const StereoRequest& request, StereoResponse* response) {
    grpc::ClientContext context;
    context.set_deadline(absl::ToChronoTime(absl::Now() + absl::Seconds(120)));
    return stub_->EstimateStereo(&context, request, response);
  }

  testing::FakeEngineLog mono_log_;
  std::unique_ptr<DepthServer> server_;
  std::unique_ptr<depth::v1::DepthService::Stub> stub_;
};

// Median relative depth error over the valid pixels of `region`, and the
// valid fraction there.
struct DepthError {
  double median_relative = 1;
  double valid_fraction = 0;
};

template <typename Expected>
DepthError MeasureDepth(const cv::Mat& depth, const cv::Rect& region, Expected expected) {
  std::vector<double> errors;
  for (int y = region.y; y < region.y + region.height; ++y) {
    for (int x = region.x; x < region.x + region.width; ++x) {
      const float z = depth.at<float>(y, x);
      if (std::isnan(z)) continue;
      const double want = expected(x, y);
      errors.push_back(std::abs(z - want) / want);
    }
  }
  DepthError e;
  e.valid_fraction = double(errors.size()) / region.area();
  if (errors.empty()) return e;
  std::nth_element(errors.begin(), errors.begin() + errors.size() / 2, errors.end());
  e.median_relative = errors[errors.size() / 2];
  return e;
}

TEST_F(GeometryServiceTest, SyntheticPlaneThroughADistortedCalibration) {
  const testing::SyntheticRig rig;
  const double plane_z = 1.5;
  cv::Mat left, right;
  testing::RenderRawPair(rig, plane_z, testing::PlaneTexture(), &left, &right);
  StereoRequest request;
  SetRaw(left, request.mutable_left());
  SetRaw(right, request.mutable_right());
  *request.mutable_calibration() = rig.Proto();
  for (auto o : {depth::v1::OUTPUT_DISPARITY, depth::v1::OUTPUT_DEPTH, depth::v1::OUTPUT_POINT_CLOUD}) {
    request.mutable_options()->add_outputs(o);
  }
  for (int round = 0; round < 2; ++round) {
    StereoResponse response;
    grpc::Status status = Stereo(request, &response);
    ASSERT_TRUE(status.ok()) << status.error_message();
    const depth::v1::Rectification& rect = response.rectification();
    ASSERT_EQ(rect.width(), uint32_t(rig.width));
    const cv::Matx33d r1 = Matx33(rect.r1());
    const cv::Matx34d p1 = Matx34(rect.p1());
    const cv::Mat depth = Decoded(response.depth());
    const cv::Mat points = Decoded(response.point_cloud());
    ASSERT_EQ(points.type(), CV_32FC3);
    // The central region (SGBM leaves the borders and the plane's edges).
    const cv::Rect region(rig.width / 4, rig.height / 4, rig.width / 2, rig.height / 2);
    const DepthError e = MeasureDepth(depth, region, [&](int x, int y) {
      return testing::RectifiedPlaneDepth(r1, p1, plane_z, x, y);
    });
    RecordProperty("unrectified_median_relative_depth_error", std::to_string(e.median_relative));
    EXPECT_LT(e.median_relative, 0.01);
    EXPECT_GT(e.valid_fraction, 0.8);
    // Points lie on the plane Z = plane_z of the raw left camera: R1^T p.
    std::vector<double> plane_errors;
    for (int y = region.y; y < region.y + region.height; y += 4) {
      for (int x = region.x; x < region.x + region.width; x += 4) {
        const cv::Vec3f p = points.at<cv::Vec3f>(y, x);
        if (std::isnan(p[2])) continue;
        plane_errors.push_back(std::abs((r1.t() * cv::Vec3d(p))[2] - plane_z));
      }
    }
    ASSERT_FALSE(plane_errors.empty());
    std::nth_element(plane_errors.begin(), plane_errors.begin() + plane_errors.size() / 2,
                     plane_errors.end());
    EXPECT_LT(plane_errors[plane_errors.size() / 2], 0.01 * plane_z);
  }
  // The second call reused the tables.
  const std::string metrics = server_->metrics().Serialize();
  EXPECT_TRUE(absl::StrContains(metrics, "depth_rectification_cache_events_total{event=\"miss\"} 1"))
      << metrics;
  EXPECT_TRUE(absl::StrContains(metrics, "depth_rectification_cache_events_total{event=\"hit\"} 1"));
}

TEST_F(GeometryServiceTest, FisheyeRigIsRectifiedWithItsOwnModel) {
  const testing::SyntheticRig rig = testing::SyntheticRig::Fisheye();
  // Nearer than the pinhole rig's plane: the same disparities with half the focal length.
  const double plane_z = 0.75;
  cv::Mat left, right;
  testing::RenderRawPair(rig, plane_z, testing::PlaneTexture(), &left, &right);
  auto measure = [&](const depth::v1::StereoCalibration& calibration) {
    StereoRequest request;
    SetRaw(left, request.mutable_left());
    SetRaw(right, request.mutable_right());
    *request.mutable_calibration() = calibration;
    request.mutable_options()->add_outputs(depth::v1::OUTPUT_DEPTH);
    StereoResponse response;
    grpc::Status status = Stereo(request, &response);
    EXPECT_TRUE(status.ok()) << status.error_message();
    const cv::Matx33d r1 = Matx33(response.rectification().r1());
    const cv::Matx34d p1 = Matx34(response.rectification().p1());
    const cv::Rect region(rig.width / 4, rig.height / 4, rig.width / 2, rig.height / 2);
    return MeasureDepth(Decoded(response.depth()), region, [&](int x, int y) {
      return testing::RectifiedPlaneDepth(r1, p1, plane_z, x, y);
    });
  };
  depth::v1::StereoCalibration calibration = rig.Proto();
  calibration.set_image_width(uint32_t(rig.width));
  calibration.set_image_height(uint32_t(rig.height));
  const DepthError fisheye = measure(calibration);
  RecordProperty("fisheye_median_relative_depth_error", std::to_string(fisheye.median_relative));
  EXPECT_LT(fisheye.median_relative, 0.01);
  EXPECT_GT(fisheye.valid_fraction, 0.8);
  // The same four coefficients read as OpenCV's k1 k2 p1 p2, as before the
  // distortion model existed: the depth is wrong.
  for (auto* camera : {calibration.mutable_left(), calibration.mutable_right()}) {
    camera->set_distortion_model(depth::v1::DISTORTION_MODEL_UNSPECIFIED);
  }
  const DepthError misread = measure(calibration);
  RecordProperty("misread_median_relative_depth_error", std::to_string(misread.median_relative));
  EXPECT_GT(misread.median_relative, 0.03);
}

TEST_F(GeometryServiceTest, SyntheticPlaneAlreadyRectifiedWithDoffs) {
  const testing::RectifiedRig rig;
  const double plane_z = 1.5;
  cv::Mat left, right;
  rig.Render(plane_z, testing::PlaneTexture(), &left, &right);
  StereoRequest request;
  SetRaw(left, request.mutable_left());
  SetRaw(right, request.mutable_right());
  *request.mutable_calibration() = rig.Proto();
  request.mutable_options()->add_outputs(depth::v1::OUTPUT_DEPTH);
  request.mutable_options()->add_outputs(depth::v1::OUTPUT_POINT_CLOUD);
  request.mutable_options()->set_encoding(depth::v1::MAP_ENCODING_FLOAT16);
  StereoResponse response;
  grpc::Status status = Stereo(request, &response);
  ASSERT_TRUE(status.ok()) << status.error_message();
  const cv::Mat depth = Decoded(response.depth());
  const cv::Rect region(rig.width / 4, rig.height / 4, rig.width / 2, rig.height / 2);
  const DepthError e = MeasureDepth(depth, region, [&](int, int) { return plane_z; });
  RecordProperty("rectified_median_relative_depth_error", std::to_string(e.median_relative));
  EXPECT_LT(e.median_relative, 0.01);
  EXPECT_GT(e.valid_fraction, 0.8);
  const cv::Vec3f p = Decoded(response.point_cloud()).at<cv::Vec3f>(region.y, region.x);
  if (!std::isnan(p[2])) {
    EXPECT_NEAR(p[0], (region.x - rig.cx_left) * p[2] / rig.f, 2e-3);
  }
  // No rectification tables for an already rectified pair.
  EXPECT_FALSE(absl::StrContains(server_->metrics().Serialize(),
                                 "depth_rectification_cache_events_total{event=\"miss\"}"));
}

TEST_F(GeometryServiceTest, RefusalsNameTheField) {
  const testing::SyntheticRig rig;
  cv::Mat image(rig.height, rig.width, CV_8UC3, cv::Scalar(90, 20, 200));
  StereoRequest request;
  SetRaw(image, request.mutable_left());
  SetRaw(image, request.mutable_right());
  *request.mutable_calibration() = rig.Proto();
  request.mutable_calibration()->set_rotation(0, 2.0);
  StereoResponse response;
  grpc::Status status = Stereo(request, &response);
  EXPECT_EQ(status.error_code(), grpc::StatusCode::INVALID_ARGUMENT);
  EXPECT_TRUE(absl::StartsWith(status.error_message(), "calibration.rotation")) << status.error_message();

  // A calibration made at twice the images' size, whose cx still falls inside them.
  *request.mutable_calibration() = rig.Proto();
  request.mutable_calibration()->set_image_width(uint32_t(2 * rig.width));
  request.mutable_calibration()->set_image_height(uint32_t(2 * rig.height));
  status = Stereo(request, &response);
  EXPECT_EQ(status.error_code(), grpc::StatusCode::INVALID_ARGUMENT);
  EXPECT_TRUE(absl::StartsWith(status.error_message(),
                               "calibration.image_width: the calibration was made at 640x480 but "
                               "the images are 320x240"))
      << status.error_message();

  StereoRequest policy;
  SetRaw(image, policy.mutable_left());
  SetRaw(image, policy.mutable_right());
  policy.mutable_options()->set_frame_policy(depth::v1::FramePolicy(9));
  status = Stereo(policy, &response);
  EXPECT_EQ(status.error_code(), grpc::StatusCode::INVALID_ARGUMENT);
  EXPECT_TRUE(absl::StartsWith(status.error_message(), "options.frame_policy")) << status.error_message();

  StereoRequest mixed = policy;
  mixed.clear_options();
  cv::Mat gray(rig.height, rig.width, CV_8UC1, cv::Scalar(7));
  SetRaw(gray, mixed.mutable_right());
  status = Stereo(mixed, &response);
  EXPECT_EQ(status.error_code(), grpc::StatusCode::INVALID_ARGUMENT);
  EXPECT_TRUE(absl::StartsWith(status.error_message(), "left, right")) << status.error_message();
}

TEST_F(GeometryServiceTest, GrayPairRunsSingleChannelAndTheVfmSeesRgb) {
  testing::RectifiedRig rig;
  cv::Mat left, right, left_gray, right_gray;
  rig.Render(1.5, testing::PlaneTexture(), &left, &right);
  cv::cvtColor(left, left_gray, cv::COLOR_RGB2GRAY);
  cv::cvtColor(right, right_gray, cv::COLOR_RGB2GRAY);
  StereoRequest request;
  SetRaw(left_gray, request.mutable_left());
  SetRaw(right_gray, request.mutable_right());
  for (auto o : {depth::v1::OUTPUT_DISPARITY, depth::v1::OUTPUT_MONO_LEFT,
                 depth::v1::OUTPUT_STEREO_CONFIDENCE, depth::v1::OUTPUT_DISPARITY_RIGHT}) {
    request.mutable_options()->add_outputs(o);
  }
  request.mutable_options()->set_min_confidence(0.5f);
  StereoResponse response;
  // The fake VFM converts RGB to gray: a gray image would fail its call.
  grpc::Status status = Stereo(request, &response);
  ASSERT_TRUE(status.ok()) << status.error_message();
  EXPECT_TRUE(response.has_mono_left());
  EXPECT_GT(mono_log_.items.load(), 0);
  const cv::Mat d = Decoded(response.disparity()), c = Decoded(response.stereo_confidence());
  EXPECT_TRUE(response.has_disparity_right());
  for (int i = 0; i < int(d.total()); ++i) {
    if (c.at<float>(i) < 0.5f) EXPECT_EQ(d.at<float>(i), 0.0f);
  }
  // The same pair in RGB gives the same disparity (SGBM matches gray).
  StereoRequest rgb = request;
  SetRaw(left, rgb.mutable_left());
  SetRaw(right, rgb.mutable_right());
  StereoResponse rgb_response;
  ASSERT_TRUE(Stereo(rgb, &rgb_response).ok());
  EXPECT_EQ(cv::norm(d, Decoded(rgb_response.disparity()), cv::NORM_INF), 0.0);
}

// OpenCV's sample stereo pairs: calibrate here, then measure the board.
struct ChessboardCalibration {
  cv::Mat k1, d1, k2, d2, r, t;
  double rms = 0;
  std::vector<std::vector<cv::Point2f>> left_corners;
  std::vector<cv::Mat> left_images, right_images;
};

bool CalibrateChessboards(const cv::Size& board, double square, ChessboardCalibration* out) {
  std::vector<std::vector<cv::Point3f>> object;
  std::vector<std::vector<cv::Point2f>> left_points, right_points;
  std::vector<cv::Point3f> grid;
  for (int y = 0; y < board.height; ++y) {
    for (int x = 0; x < board.width; ++x) grid.emplace_back(float(x * square), float(y * square), 0.f);
  }
  cv::Size size;
  for (int i = 1; i <= 14; ++i) {
    char name[16];
    std::snprintf(name, sizeof(name), "%02d.jpg", i);
    const cv::Mat l = cv::imread(absl::StrCat(kChessboardDir, "/left", name), cv::IMREAD_GRAYSCALE);
    const cv::Mat r = cv::imread(absl::StrCat(kChessboardDir, "/right", name), cv::IMREAD_GRAYSCALE);
    if (l.empty() || r.empty()) continue;  // the sample set has no pair 10
    std::vector<cv::Point2f> cl, cr;
    if (!cv::findChessboardCorners(l, board, cl) || !cv::findChessboardCorners(r, board, cr)) continue;
    const auto criteria = cv::TermCriteria(cv::TermCriteria::COUNT + cv::TermCriteria::EPS, 30, 0.01);
    cv::cornerSubPix(l, cl, cv::Size(11, 11), cv::Size(-1, -1), criteria);
    cv::cornerSubPix(r, cr, cv::Size(11, 11), cv::Size(-1, -1), criteria);
    object.push_back(grid);
    left_points.push_back(cl);
    right_points.push_back(cr);
    out->left_images.push_back(l);
    out->right_images.push_back(r);
    size = l.size();
  }
  if (object.size() < 6) return false;
  std::vector<cv::Mat> rvecs, tvecs;
  cv::calibrateCamera(object, left_points, size, out->k1, out->d1, rvecs, tvecs);
  cv::calibrateCamera(object, right_points, size, out->k2, out->d2, rvecs, tvecs);
  cv::Mat e, f;
  out->rms = cv::stereoCalibrate(object, left_points, right_points, out->k1, out->d1, out->k2,
                                 out->d2, size, out->r, out->t, e, f, cv::CALIB_FIX_INTRINSIC);
  out->left_corners = left_points;
  return true;
}

depth::v1::StereoCalibration ToProto(const ChessboardCalibration& c) {
  depth::v1::StereoCalibration p;
  auto camera = [](const cv::Mat& k, const cv::Mat& d, depth::v1::CameraIntrinsics* out) {
    out->set_fx(k.at<double>(0, 0));
    out->set_fy(k.at<double>(1, 1));
    out->set_cx(k.at<double>(0, 2));
    out->set_cy(k.at<double>(1, 2));
    for (int i = 0; i < int(d.total()); ++i) out->add_distortion(d.at<double>(i));
  };
  camera(c.k1, c.d1, p.mutable_left());
  camera(c.k2, c.d2, p.mutable_right());
  for (int i = 0; i < 9; ++i) p.add_rotation(c.r.at<double>(i));
  for (int i = 0; i < 3; ++i) p.add_translation(c.t.at<double>(i));
  return p;
}

TEST_F(GeometryServiceTest, ChessboardCornersTriangulateToTheBoardSpacing) {
  if (!std::ifstream(absl::StrCat(kChessboardDir, "/left01.jpg")).good()) {
    GTEST_SKIP() << "opencv-doc's chessboard pairs are not installed";
  }
  const cv::Size board(9, 6);
  const double square = 0.025;  // metres: depth and points come in metres
  ChessboardCalibration calib;
  ASSERT_TRUE(CalibrateChessboards(board, square, &calib));
  RecordProperty("stereo_calibration_rms_px", std::to_string(calib.rms));
  EXPECT_LT(calib.rms, 1.0);

  std::vector<double> spacing_errors;
  int corners_used = 0, corners_total = 0;
  for (size_t pair = 0; pair < calib.left_images.size(); ++pair) {
    StereoRequest request;
    SetRaw(calib.left_images[pair], request.mutable_left());
    SetRaw(calib.right_images[pair], request.mutable_right());
    *request.mutable_calibration() = ToProto(calib);
    request.mutable_options()->add_outputs(depth::v1::OUTPUT_POINT_CLOUD);
    request.mutable_options()->set_max_disparity(240);
    StereoResponse response;
    grpc::Status status = Stereo(request, &response);
    ASSERT_TRUE(status.ok()) << status.error_message();
    const cv::Mat points = Decoded(response.point_cloud());
    const depth::v1::Rectification& rect = response.rectification();
    const cv::Matx33d r1 = Matx33(rect.r1());
    const cv::Matx34d p1 = Matx34(rect.p1());
    std::vector<cv::Point2f> rectified;
    cv::undistortPoints(calib.left_corners[pair], rectified, calib.k1, calib.d1, r1, p1);
    // Each corner's depth: the median Z of the cloud's valid pixels around
    // it; its X and Y from its sub-pixel rectified position.
    std::vector<cv::Vec3d> corner_points(rectified.size(), cv::Vec3d(NAN, NAN, NAN));
    for (size_t i = 0; i < rectified.size(); ++i) {
      ++corners_total;
      const int cx = int(std::lround(rectified[i].x)), cy = int(std::lround(rectified[i].y));
      std::vector<float> zs;
      for (int y = cy - 1; y <= cy + 1; ++y) {
        for (int x = cx - 1; x <= cx + 1; ++x) {
          if (x < 0 || y < 0 || x >= points.cols || y >= points.rows) continue;
          const float z = points.at<cv::Vec3f>(y, x)[2];
          if (!std::isnan(z)) zs.push_back(z);
        }
      }
      if (zs.size() < 3) continue;
      std::nth_element(zs.begin(), zs.begin() + zs.size() / 2, zs.end());
      const double z = zs[zs.size() / 2];
      corner_points[i] = cv::Vec3d((rectified[i].x - p1(0, 2)) * z / p1(0, 0),
                                   (rectified[i].y - p1(1, 2)) * z / p1(1, 1), z);
      ++corners_used;
    }
    for (int y = 0; y < board.height; ++y) {
      for (int x = 0; x < board.width; ++x) {
        const cv::Vec3d& a = corner_points[size_t(y * board.width + x)];
        for (const auto& [dx, dy] : {std::pair{1, 0}, std::pair{0, 1}}) {
          if (x + dx >= board.width || y + dy >= board.height) continue;
          const cv::Vec3d& b = corner_points[size_t((y + dy) * board.width + x + dx)];
          if (std::isnan(a[2]) || std::isnan(b[2])) continue;
          spacing_errors.push_back(cv::norm(a - b) - square);
        }
      }
    }
  }
  ASSERT_GT(spacing_errors.size(), 100u);
  // Robust figures: a few corners sit on SGBM mismatches (wrong disparity
  // on the board's repetitive pattern), which a mean would let dominate.
  std::vector<double> abs_errors;
  for (double e : spacing_errors) abs_errors.push_back(std::abs(e));
  std::sort(abs_errors.begin(), abs_errors.end());
  auto percentile = [&](double q) { return abs_errors[size_t(q * (abs_errors.size() - 1))]; };
  const double within = double(std::count_if(abs_errors.begin(), abs_errors.end(),
                                             [&](double e) { return e <= 0.05 * square; })) /
                        abs_errors.size();
  double inlier_sum = 0;
  int inliers = 0;
  for (double e : spacing_errors) {
    if (std::abs(e) <= 0.05 * square) {
      inlier_sum += e;
      ++inliers;
    }
  }
  std::printf("chessboard: pairs=%zu corners_used=%d/%d spacings=%zu median_abs_error_mm=%.3f "
              "p90_abs_error_mm=%.3f within_5pct=%.3f inlier_mean_error_mm=%.3f calib_rms_px=%.3f\n",
              calib.left_images.size(), corners_used, corners_total, spacing_errors.size(),
              percentile(0.5) * 1e3, percentile(0.9) * 1e3, within, inlier_sum / inliers * 1e3,
              calib.rms);
  RecordProperty("spacing_median_abs_error_mm", std::to_string(percentile(0.5) * 1e3));
  // 25 mm squares at about 0.3-0.5 m: a 0.25 px disparity error is ~1% of Z.
  EXPECT_LT(percentile(0.5), 0.02 * square);
  EXPECT_LT(std::abs(inlier_sum / inliers), 0.01 * square);
  EXPECT_GT(within, 0.85);
  EXPECT_GT(corners_used, corners_total * 3 / 4);
}

}  // namespace
}  // namespace depth::server
