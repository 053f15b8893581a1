#include "server/codec/stereo_request.h"

#include <gtest/gtest.h>

#include <string>

#include <opencv2/core.hpp>

#include "absl/strings/match.h"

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
  o.add_outputs(depth::v1::OUTPUT_DEPTH);
  ExpectInvalid(PlanResponse(o).status(), "options.outputs");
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

void SetRawGray(int w, int h, depth::v1::Image* image) {
  image->set_width(uint32_t(w));
  image->set_height(uint32_t(h));
  image->set_format(depth::v1::PIXEL_FORMAT_GRAY8);
  image->set_data(std::string(size_t(w) * size_t(h), '\x40'));
}

TEST(PrepareStereoTest, GrayPairsStayGrayAndAMixedPairIsRefused) {
  const RequestLimits limits;
  StereoRequest gray;
  SetRawGray(8, 6, gray.mutable_left());
  SetRawGray(8, 6, gray.mutable_right());
  absl::StatusOr<PreparedStereo> prepared = PrepareStereo(gray, {}, limits);
  ASSERT_TRUE(prepared.ok()) << prepared.status();
  EXPECT_EQ(prepared->job.input.left_rgb.type(), CV_8UC1);
  EXPECT_EQ(prepared->job.input.right_rgb.type(), CV_8UC1);

  StereoRequest mixed = RawPair(8, 6);
  SetRawGray(8, 6, mixed.mutable_right());
  const absl::Status refused = PrepareStereo(mixed, {}, limits).status();
  ExpectInvalid(refused, "left, right");
  EXPECT_TRUE(absl::StrContains(refused.message(), "left colour, right gray")) << refused;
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

}  // namespace
}  // namespace depth::server
