#include "server/codec/stereo_request.h"

#include <gtest/gtest.h>

#include <cmath>
#include <string>

#include <opencv2/core.hpp>
#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>

#include "absl/strings/match.h"
#include "proto/wire/image_codec.h"
#include "proto/wire/map_codec.h"
#include "tests/server/codec/exif_jpeg.h"
#include "tests/server/codec/synthetic_stereo.h"

namespace depth::server {
namespace {

using depth::v1::StereoOptions;
using depth::v1::StereoRequest;

void SetRawRgb(int w, int h, depth::v1::Image* image) {
  image->set_width(uint32_t(w));
  image->set_height(uint32_t(h));
  image->set_format(depth::v1::PIXEL_FORMAT_RGB8);
  image->set_data(std::string(size_t(w) * size_t(h) * 3, '\x40'));
}

StereoRequest RawPair(int w, int h) {
  StereoRequest request;
  SetRawRgb(w, h, request.mutable_left());
  SetRawRgb(w, h, request.mutable_right());
  return request;
}

void ExpectInvalid(const absl::Status& s, const std::string& field) {
  EXPECT_EQ(s.code(), absl::StatusCode::kInvalidArgument) << s;
  EXPECT_TRUE(absl::StartsWith(s.message(), field)) << s << " does not start with " << field;
}

TEST(PlanResponseTest, DefaultsToDisparityAndConfidenceAsFloat32) {
  absl::StatusOr<ResponsePlan> plan = PlanResponse(StereoOptions());
  ASSERT_TRUE(plan.ok());
  EXPECT_TRUE(plan->disparity && plan->confidence);
  EXPECT_FALSE(plan->depth || plan->mono_left || plan->scaled_mono_left);
  EXPECT_EQ(plan->encoding, depth::v1::MAP_ENCODING_FLOAT32);

  StereoOptions with_baseline;
  with_baseline.set_focal_baseline(100);
  EXPECT_TRUE(PlanResponse(with_baseline)->depth);
}

TEST(PlanResponseTest, NamesTheBadField) {
  StereoOptions o;
  o.set_encoding(depth::v1::MapEncoding(99));
  ExpectInvalid(PlanResponse(o).status(), "options.encoding");
  o = StereoOptions();
  o.set_png16_scale(-1);
  ExpectInvalid(PlanResponse(o).status(), "options.png16_scale");
  o = StereoOptions();
  o.set_frame_policy(depth::v1::FramePolicy(9));
  ExpectInvalid(PlanResponse(o).status(), "options.frame_policy");
  o = StereoOptions();
  o.set_min_confidence(1.5f);
  ExpectInvalid(PlanResponse(o).status(), "options.min_confidence");
  o = StereoOptions();
  o.add_outputs(depth::v1::OUTPUT_POINT_CLOUD);
  o.set_encoding(depth::v1::MAP_ENCODING_PNG16);
  ExpectInvalid(PlanResponse(o).status(), "options.encoding");
  o = StereoOptions();
  o.add_outputs(depth::v1::OUTPUT_CONFIDENCE);
  o.add_outputs(depth::v1::Output(77));
  ExpectInvalid(PlanResponse(o).status(), "options.outputs[1]");
}

TEST(PrepareStereoTest, BuildsTheJobFromTheRequest) {
  RequestLimits limits;
  limits.default_iterations = 12;
  limits.min_iterations = 3;
  StereoOptions options;
  options.add_outputs(depth::v1::OUTPUT_MONO_LEFT);
  absl::StatusOr<PreparedStereo> prepared = PrepareStereo(RawPair(8, 6), options, limits);
  ASSERT_TRUE(prepared.ok()) << prepared.status();
  EXPECT_EQ(prepared->job.input.left_rgb.size(), cv::Size(8, 6));
  EXPECT_EQ(prepared->job.input.iterations, 12);
  EXPECT_EQ(prepared->job.input.min_iterations, 3);
  EXPECT_TRUE(prepared->job.want_mono);
  EXPECT_TRUE(prepared->job.input.mono_left.empty());

  options.set_iterations(5);
  EXPECT_EQ(PrepareStereo(RawPair(8, 6), options, limits)->job.input.iterations, 5);
}

TEST(PrepareStereoTest, NamesTheBadField) {
  const RequestLimits limits;
  StereoOptions options;
  options.set_iterations(limits.max_iterations + 1);
  ExpectInvalid(PrepareStereo(RawPair(8, 6), options, limits).status(), "options.iterations");

  StereoRequest no_right = RawPair(8, 6);
  no_right.clear_right();
  ExpectInvalid(PrepareStereo(no_right, {}, limits).status(), "right: missing");

  StereoRequest sizes = RawPair(8, 6);
  SetRawRgb(8, 7, sizes.mutable_right());
  ExpectInvalid(PrepareStereo(sizes, {}, limits).status(), "right: size 8x7");

  StereoRequest one_mono = RawPair(8, 6);
  one_mono.mutable_mono_left()->set_width(8);
  ExpectInvalid(PrepareStereo(one_mono, {}, limits).status(), "mono_right: missing");
}

TEST(CheckResponseFitsTest, RawMapsAreCountedBeforeCompute) {
  RequestLimits limits;
  limits.max_response_bytes = 1 << 20;
  // 2 float32 maps of 256x256 are 512 KiB; 4 of them are 1 MiB plus the fields.
  EXPECT_TRUE(CheckResponseFits(2, depth::v1::MAP_ENCODING_FLOAT32, 256, 256, 0, limits).ok());
  const absl::Status over =
      CheckResponseFits(4, depth::v1::MAP_ENCODING_FLOAT32, 256, 256, 0, limits);
  EXPECT_EQ(over.code(), absl::StatusCode::kResourceExhausted);
  EXPECT_NE(over.message().find("4 map(s) of 256x256 as MAP_ENCODING_FLOAT32"),
            absl::string_view::npos)
      << over;
  EXPECT_TRUE(CheckResponseFits(4, depth::v1::MAP_ENCODING_FLOAT16, 256, 256, 0, limits).ok());
  EXPECT_EQ(CheckResponseFits(4, depth::v1::MAP_ENCODING_UNSPECIFIED, 256, 256, 0, limits).code(),
            absl::StatusCode::kResourceExhausted);
  EXPECT_FALSE(CheckResponseFits(2, depth::v1::MAP_ENCODING_FLOAT32, 256, 256, 600 << 10, limits)
                   .ok());
  // PNG16's size is known only once compressed; no limit means no check.
  EXPECT_TRUE(CheckResponseFits(7, depth::v1::MAP_ENCODING_PNG16, 4096, 4096, 0, limits).ok());
  EXPECT_TRUE(CheckResponseFits(7, depth::v1::MAP_ENCODING_FLOAT32, 4096, 4096, 0, {}).ok());
}

TEST(PrepareStereoTest, RefusesAResponseThatCannotFit) {
  RequestLimits limits;
  limits.max_response_bytes = 64 << 10;
  EXPECT_TRUE(PrepareStereo(RawPair(64, 64), {}, limits).ok());  // 2 x 16 KiB
  StereoOptions all;
  for (auto o : {depth::v1::OUTPUT_DISPARITY, depth::v1::OUTPUT_CONFIDENCE,
                 depth::v1::OUTPUT_SCALED_MONO_LEFT, depth::v1::OUTPUT_SCALED_MONO_RIGHT}) {
    all.add_outputs(o);
  }
  EXPECT_EQ(PrepareStereo(RawPair(64, 64), all, limits).status().code(),
            absl::StatusCode::kResourceExhausted);
}

void SetGray(int w, int h, depth::v1::Image* image) {
  image->set_width(uint32_t(w));
  image->set_height(uint32_t(h));
  image->set_format(depth::v1::PIXEL_FORMAT_GRAY8);
  image->set_data(std::string(size_t(w) * size_t(h), '\x50'));
}

void SetPng(const cv::Mat& m, depth::v1::Image* image) {
  std::vector<uchar> bytes;
  ASSERT_TRUE(cv::imencode(".png", m, bytes));
  image->set_format(depth::v1::PIXEL_FORMAT_ENCODED);
  image->set_data(std::string(bytes.begin(), bytes.end()));
}

TEST(PrepareStereoTest, GrayPairsStaySingleChannelWithRgbReplicasForTheVfm) {
  StereoRequest request;
  SetGray(8, 6, request.mutable_left());
  SetGray(8, 6, request.mutable_right());
  absl::StatusOr<PreparedStereo> prepared = PrepareStereo(request, {}, {});
  ASSERT_TRUE(prepared.ok()) << prepared.status();
  EXPECT_EQ(prepared->job.input.left_rgb.type(), CV_8UC1);
  EXPECT_EQ(prepared->job.input.right_rgb.type(), CV_8UC1);
  ASSERT_EQ(prepared->job.vfm_left_rgb.type(), CV_8UC3);
  EXPECT_EQ(prepared->job.vfm_left_rgb.at<cv::Vec3b>(2, 3), cv::Vec3b(0x50, 0x50, 0x50));

  // 16-bit gray PNGs: CV_16UC1 for the engine, x / 65535 as 8 bits for the VFM.
  StereoRequest png16;
  SetPng(cv::Mat(6, 8, CV_16UC1, cv::Scalar(65535)), png16.mutable_left());
  SetPng(cv::Mat(6, 8, CV_16UC1, cv::Scalar(257 * 10)), png16.mutable_right());
  prepared = PrepareStereo(png16, {}, {});
  ASSERT_TRUE(prepared.ok()) << prepared.status();
  EXPECT_EQ(prepared->job.input.left_rgb.type(), CV_16UC1);
  EXPECT_EQ(prepared->job.vfm_left_rgb.at<cv::Vec3b>(0, 0), cv::Vec3b(255, 255, 255));
  EXPECT_EQ(prepared->job.vfm_right_rgb.at<cv::Vec3b>(0, 0), cv::Vec3b(10, 10, 10));

  // Colour pairs keep using their own images for the VFM.
  prepared = PrepareStereo(RawPair(8, 6), {}, {});
  ASSERT_TRUE(prepared.ok());
  EXPECT_EQ(prepared->job.input.left_rgb.type(), CV_8UC3);
  EXPECT_TRUE(prepared->job.vfm_left_rgb.empty());

  StereoRequest mixed = RawPair(8, 6);
  SetGray(8, 6, mixed.mutable_right());
  ExpectInvalid(PrepareStereo(mixed, {}, {}).status(), "left, right: one gray and one colour");
  StereoRequest depths;
  SetGray(8, 6, depths.mutable_left());
  SetPng(cv::Mat(6, 8, CV_16UC1, cv::Scalar(300)), depths.mutable_right());
  ExpectInvalid(PrepareStereo(depths, {}, {}).status(), "left, right: gray images of different");
}

TEST(PrepareStereoTest, RightViewSearchRangeAndGeometryRequirements) {
  StereoOptions options;
  options.add_outputs(depth::v1::OUTPUT_DISPARITY);
  EXPECT_FALSE(PrepareStereo(RawPair(64, 8), options, {})->job.input.want_right_view);
  for (auto output : {depth::v1::OUTPUT_DISPARITY_RIGHT, depth::v1::OUTPUT_STEREO_CONFIDENCE}) {
    StereoOptions o;
    o.add_outputs(output);
    EXPECT_TRUE(PrepareStereo(RawPair(64, 8), o, {})->job.input.want_right_view);
  }
  options.set_min_confidence(0.5f);
  EXPECT_TRUE(PrepareStereo(RawPair(64, 8), options, {})->job.input.want_right_view);

  options.set_max_disparity(40);
  EXPECT_EQ(PrepareStereo(RawPair(64, 8), options, {})->job.input.max_disparity, 40);
  options.set_max_disparity(65);
  ExpectInvalid(PrepareStereo(RawPair(64, 8), options, {}).status(),
                "options.max_disparity: 65 exceeds the image width 64");

  StereoOptions depth;
  depth.add_outputs(depth::v1::OUTPUT_DEPTH);
  ExpectInvalid(PrepareStereo(RawPair(64, 8), depth, {}).status(), "options.outputs: OUTPUT_DEPTH");
  depth.set_focal_baseline(30);
  EXPECT_TRUE(PrepareStereo(RawPair(64, 8), depth, {}).ok());
  StereoOptions cloud;
  cloud.add_outputs(depth::v1::OUTPUT_POINT_CLOUD);
  cloud.set_focal_baseline(30);
  ExpectInvalid(PrepareStereo(RawPair(64, 8), cloud, {}).status(),
                "options.outputs: OUTPUT_POINT_CLOUD needs calibration");
}

TEST(PrepareStereoTest, StillOpenRunsBetweenTheTwoDecodesAndEndsPreparation) {
  int checks = 0;
  const absl::Status cancelled = PrepareStereo(RawPair(8, 6), {}, {}, [&checks] {
                                   ++checks;
                                   return absl::CancelledError("gone");
                                 }).status();
  EXPECT_EQ(cancelled.code(), absl::StatusCode::kCancelled);
  EXPECT_EQ(checks, 1);
  // A bad left view fails before the check.
  StereoRequest bad_left = RawPair(8, 6);
  bad_left.mutable_left()->set_width(9);
  checks = 0;
  EXPECT_EQ(PrepareStereo(bad_left, {}, {}, [&checks] {
              ++checks;
              return absl::OkStatus();
            }).status().code(),
            absl::StatusCode::kInvalidArgument);
  EXPECT_EQ(checks, 0);
}

TEST(PrepareStereoTest, CalibrationAgainstFocalBaselineAndTheImageSize) {
  const testing::RectifiedRig rig;
  StereoRequest request = RawPair(rig.width, rig.height);
  *request.mutable_calibration() = rig.Proto();
  StereoOptions options;
  options.add_outputs(depth::v1::OUTPUT_POINT_CLOUD);
  absl::StatusOr<PreparedStereo> prepared = PrepareStereo(request, options, {});
  ASSERT_TRUE(prepared.ok()) << prepared.status();
  ASSERT_TRUE(prepared->plan.geometry.has_value());
  EXPECT_DOUBLE_EQ(prepared->plan.geometry->focal_baseline, rig.f * rig.baseline);
  EXPECT_DOUBLE_EQ(prepared->plan.geometry->doffs, rig.cx_right - rig.cx_left);
  EXPECT_TRUE(prepared->plan.rectification.has_value());

  options.set_focal_baseline(rig.f * rig.baseline * 1.01);  // within 2%
  EXPECT_TRUE(PrepareStereo(request, options, {}).ok());
  options.set_focal_baseline(rig.f * rig.baseline * 1000);  // millimetres for metres
  ExpectInvalid(PrepareStereo(request, options, {}).status(), "options.focal_baseline");
  StereoOptions huge;
  huge.set_focal_baseline(1e300);
  ExpectInvalid(PlanResponse(huge).status(), "options.focal_baseline: must be between 0 and 1e+12");

  StereoRequest small = RawPair(rig.width / 2, rig.height / 2);
  *small.mutable_calibration() = rig.Proto();
  ExpectInvalid(PrepareStereo(small, {}, {}).status(), "calibration.left.cy: 120 is outside");
}

TEST(PrepareStereoTest, UnrectifiedCalibrationRemapsViewsAndClientMonoMaps) {
  const testing::SyntheticRig rig;
  StereoRequest request;
  cv::Mat ramp(rig.height, rig.width, CV_8UC3), mono(rig.height, rig.width, CV_32F);
  for (int x = 0; x < rig.width; ++x) {
    ramp.col(x).setTo(cv::Scalar::all(x * 255 / rig.width));
    mono.col(x).setTo(float(x) / float(rig.width));
  }
  for (depth::v1::Image* image : {request.mutable_left(), request.mutable_right()}) {
    *image = *wire::EncodeImage(ramp);
  }
  *request.mutable_mono_left() = *wire::EncodeMonoMap(mono);
  *request.mutable_mono_right() = *wire::EncodeMonoMap(mono);
  *request.mutable_calibration() = rig.Proto();
  RequestLimits limits;
  std::atomic<int> misses{0}, hits{0};
  Rectifier::Options cache;
  cache.on_event = [&](CacheEvent e) { (e == CacheEvent::kHit ? hits : misses)++; };
  limits.rectifier = std::make_shared<Rectifier>(cache);
  absl::StatusOr<PreparedStereo> prepared = PrepareStereo(request, {}, limits);
  ASSERT_TRUE(prepared.ok()) << prepared.status();
  ASSERT_TRUE(PrepareStereo(request, {}, limits).ok());
  EXPECT_EQ(misses, 1);
  EXPECT_EQ(hits, 1);

  // The same tables moved the image and the mono map: a raw column x lands
  // where undistortPoints sends it in both.
  const RectifiedGeometry& g = *prepared->plan.rectification;
  std::vector<cv::Point2d> raw{{200.0, 100.0}}, rect;
  cv::undistortPoints(raw, rect, rig.k_left, rig.d_left, g.r1, g.p1);
  const cv::Point at(int(std::lround(rect[0].x)), int(std::lround(rect[0].y)));
  EXPECT_NEAR(prepared->job.input.mono_left.at<float>(at), 200.0f / rig.width, 0.01f);
  EXPECT_NEAR(prepared->job.input.left_rgb.at<cv::Vec3b>(at)[0], 200 * 255 / rig.width, 3);
}

TEST(PrepareStereoTest, WithACalibrationExifOrientationIsIgnored) {
  const testing::RectifiedRig rig;
  cv::Mat bgr(rig.height, rig.width, CV_8UC3);
  cv::randu(bgr, 0, 255);
  std::vector<unsigned char> jpeg;
  ASSERT_TRUE(cv::imencode(".jpg", bgr, jpeg));
  const std::string plain(jpeg.begin(), jpeg.end());
  StereoRequest request;
  for (depth::v1::Image* image : {request.mutable_left(), request.mutable_right()}) {
    image->set_format(depth::v1::PIXEL_FORMAT_ENCODED);
    image->set_data(testing::WithExifOrientation(plain, 3));
  }
  cv::Mat sensor = cv::imdecode(jpeg, cv::IMREAD_COLOR), upright;
  cv::cvtColor(sensor, sensor, cv::COLOR_BGR2RGB);
  cv::rotate(sensor, upright, cv::ROTATE_180);
  absl::StatusOr<PreparedStereo> viewed = PrepareStereo(request, {}, {});
  ASSERT_TRUE(viewed.ok()) << viewed.status();
  EXPECT_EQ(cv::norm(viewed->job.input.left_rgb, upright, cv::NORM_INF), 0);
  *request.mutable_calibration() = rig.Proto();
  absl::StatusOr<PreparedStereo> calibrated = PrepareStereo(request, {}, {});
  ASSERT_TRUE(calibrated.ok()) << calibrated.status();
  EXPECT_EQ(cv::norm(calibrated->job.input.left_rgb, sensor, cv::NORM_INF), 0);
}

TEST(FillStereoResponseTest, MinConfidenceInvalidatesEveryGeometricOutput) {
  const testing::RectifiedRig rig;
  StereoRequest request = RawPair(4, 2);
  testing::RectifiedRig small = rig;
  small.cx_left = small.cx_right = 2;
  small.cy = 1;
  small.width = 4;
  small.height = 2;
  *request.mutable_calibration() = small.Proto();
  StereoOptions options;
  for (auto o : {depth::v1::OUTPUT_DISPARITY, depth::v1::OUTPUT_DEPTH, depth::v1::OUTPUT_POINT_CLOUD,
                 depth::v1::OUTPUT_STEREO_CONFIDENCE, depth::v1::OUTPUT_DISPARITY_RIGHT}) {
    options.add_outputs(o);
  }
  options.set_min_confidence(0.5f);
  absl::StatusOr<PreparedStereo> prepared = PrepareStereo(request, options, {});
  ASSERT_TRUE(prepared.ok()) << prepared.status();

  StereoJobResult result;
  result.output.disparity = cv::Mat(2, 4, CV_32F, cv::Scalar(10));
  result.output.disparity_right = cv::Mat(2, 4, CV_32F, cv::Scalar(9));
  result.output.stereo_confidence = cv::Mat(2, 4, CV_32F, cv::Scalar(0.9));
  result.output.stereo_confidence.at<float>(1, 2) = 0.1f;
  depth::v1::StereoResponse response;
  ASSERT_TRUE(FillStereoResponse(result, prepared->plan, &response).ok());
  const cv::Mat d = *wire::DecodeMap(response.disparity());
  const cv::Mat z = *wire::DecodeMap(response.depth());
  const cv::Mat p = *wire::DecodeMap(response.point_cloud());
  EXPECT_EQ(response.point_cloud().channels(), 3u);
  ASSERT_EQ(p.type(), CV_32FC3);
  EXPECT_EQ(d.at<float>(1, 2), 0.0f);
  EXPECT_TRUE(std::isnan(z.at<float>(1, 2)));
  EXPECT_TRUE(std::isnan(p.at<cv::Vec3f>(1, 2)[2]));
  EXPECT_FLOAT_EQ(z.at<float>(0, 0), float(small.f * small.baseline / 10));
  EXPECT_FLOAT_EQ(p.at<cv::Vec3f>(0, 0)[0], float((0 - 2) * small.baseline * small.f / 10 / small.f));
  EXPECT_TRUE(response.has_stereo_confidence());
  EXPECT_TRUE(response.has_disparity_right());
  EXPECT_EQ(response.rectification().p1_size(), 12);

  // An engine that left out the stereo confidence cannot honour min_confidence.
  result.output.stereo_confidence.release();
  EXPECT_EQ(FillStereoResponse(result, prepared->plan, &response).code(), absl::StatusCode::kInternal);
}

TEST(PrepareStereoTest, APointCloudCountsThreeMaps) {
  const testing::RectifiedRig rig;
  StereoRequest request = RawPair(rig.width, rig.height);
  *request.mutable_calibration() = rig.Proto();
  StereoOptions options;
  options.add_outputs(depth::v1::OUTPUT_POINT_CLOUD);
  RequestLimits limits;
  // 3 float32 channels of 320x240 are 900 KiB.
  limits.max_response_bytes = 800 << 10;
  EXPECT_EQ(PrepareStereo(request, options, limits).status().code(),
            absl::StatusCode::kResourceExhausted);
  options.set_encoding(depth::v1::MAP_ENCODING_FLOAT16);
  EXPECT_TRUE(PrepareStereo(request, options, limits).ok());
}

}  // namespace
}  // namespace depth::server
