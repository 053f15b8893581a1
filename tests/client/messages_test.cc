#include "client/messages.h"

#include <cmath>
#include <cstring>

#include <gtest/gtest.h>
#include <opencv2/core.hpp>
#include <opencv2/imgcodecs.hpp>

#include "client/file_bytes.h"
#include "proto/wire/map_codec.h"

namespace depth::client {
namespace {

StereoFrame Frame() {
  absl::StatusOr<StereoFrame> frame =
      StereoFrameFromMats(cv::Mat(4, 6, CV_8UC1, cv::Scalar(1)), cv::Mat(4, 6, CV_8UC1, cv::Scalar(2)));
  EXPECT_TRUE(frame.ok());
  return *frame;
}

TEST(MakeStereoRequestTest, SendsTheFrameAndTheOptionsAsGiven) {
  StereoFrame frame = Frame();
  frame.tag = "t7";
  frame.reset_temporal_state = true;
  StereoCallOptions options;
  SetOutputs({v1::OUTPUT_DISPARITY, v1::OUTPUT_DEPTH}, &options.stereo);
  options.stereo.set_iterations(12);
  options.stereo.set_encoding(v1::MAP_ENCODING_PNG16);
  options.stereo.set_frame_policy(v1::FRAME_POLICY_LATEST);
  options.stereo.set_vol_downsample(0);  // Set, even to 0, overrides the server's flag.
  absl::StatusOr<v1::StereoRequest> request = MakeStereoRequest(frame, options);
  ASSERT_TRUE(request.ok()) << request.status();
  EXPECT_EQ(request->tag(), "t7");
  EXPECT_TRUE(request->reset_temporal_state());
  EXPECT_EQ(request->left().data(), std::string(24, '\1'));
  EXPECT_EQ(request->right().data(), std::string(24, '\2'));
  EXPECT_FALSE(request->has_mono_left());
  EXPECT_EQ(request->options().SerializeAsString(), options.stereo.SerializeAsString());
  ASSERT_EQ(request->options().outputs_size(), 2);
  EXPECT_EQ(request->options().outputs(1), v1::OUTPUT_DEPTH);
  EXPECT_TRUE(request->options().has_vol_downsample());
  EXPECT_FALSE(request->has_calibration());
}

TEST(MakeStereoRequestTest, SendsTheCalibrationBesideTheOptions) {
  StereoCallOptions options;
  v1::StereoCalibration calibration;
  calibration.mutable_left()->set_fx(700);
  calibration.add_translation(-0.1);
  calibration.set_rectified(true);
  options.calibration = calibration;
  absl::StatusOr<v1::StereoRequest> request = MakeStereoRequest(Frame(), options);
  ASSERT_TRUE(request.ok()) << request.status();
  ASSERT_TRUE(request->has_calibration());
  EXPECT_EQ(request->calibration().left().fx(), 700);
  EXPECT_TRUE(request->calibration().rectified());
}

TEST(SetOutputsTest, ReplacesTheOutputs) {
  v1::StereoOptions options;
  options.add_outputs(v1::OUTPUT_CONFIDENCE);
  SetOutputs({v1::OUTPUT_DISPARITY, v1::OUTPUT_POINT_CLOUD}, &options);
  ASSERT_EQ(options.outputs_size(), 2);
  EXPECT_EQ(options.outputs(0), v1::OUTPUT_DISPARITY);
  EXPECT_EQ(options.outputs(1), v1::OUTPUT_POINT_CLOUD);
}

TEST(OutputNamesTest, ParsesCommaSeparatedNamesAndNamesTheBadOne) {
  absl::StatusOr<std::vector<v1::Output>> outputs =
      ParseOutputNames("disparity, point_cloud,disparity_right,stereo_confidence");
  ASSERT_TRUE(outputs.ok()) << outputs.status();
  EXPECT_EQ(*outputs, (std::vector<v1::Output>{v1::OUTPUT_DISPARITY, v1::OUTPUT_POINT_CLOUD,
                                               v1::OUTPUT_DISPARITY_RIGHT,
                                               v1::OUTPUT_STEREO_CONFIDENCE}));
  EXPECT_EQ(OutputName(v1::OUTPUT_SCALED_MONO_LEFT), "scaled_mono_left");
  const absl::Status unknown = ParseOutputNames("disparity,dept").status();
  EXPECT_EQ(unknown.code(), absl::StatusCode::kInvalidArgument);
  EXPECT_NE(unknown.message().find("unknown output 'dept'"), std::string::npos) << unknown;
  EXPECT_NE(unknown.message().find("stereo_confidence"), std::string::npos) << unknown;
  EXPECT_FALSE(ParseOutputNames("unspecified").ok());
  EXPECT_FALSE(ParseOutputNames("depth,depth").ok());
  EXPECT_FALSE(ParseOutputNames(",").ok());
}

TEST(MakeStereoRequestTest, SendsBothMonoMapsOrNone) {
  StereoFrame frame = Frame();
  frame.mono_left = cv::Mat(4, 6, CV_32FC1, cv::Scalar(0.5));
  EXPECT_EQ(MakeStereoRequest(frame, {}).status().code(), absl::StatusCode::kInvalidArgument);
  frame.mono_right = cv::Mat(4, 6, CV_32FC1, cv::Scalar(0.25));
  absl::StatusOr<v1::StereoRequest> request = MakeStereoRequest(frame, {});
  ASSERT_TRUE(request.ok());
  float first = 0;
  std::memcpy(&first, request->mono_right().data().data(), sizeof(first));
  EXPECT_EQ(first, 0.25f);
  EXPECT_EQ(request->mono_left().width(), 6u);
}

TEST(StereoFrameFromFilesTest, NamesAMissingFile) {
  absl::StatusOr<StereoFrame> frame = StereoFrameFromFiles("/no/l.png", "/no/r.png");
  EXPECT_EQ(frame.status().code(), absl::StatusCode::kNotFound);
  EXPECT_NE(frame.status().message().find("/no/l.png"), std::string::npos);
}

TEST(DecodeStereoResponseTest, DecodesReturnedMapsAndKeepsTheResponse) {
  v1::StereoResponse response;
  response.set_tag("x");
  const cv::Mat disparity(2, 3, CV_32FC1, cv::Scalar(4));
  *response.mutable_disparity() = *wire::EncodeMap(disparity, v1::MAP_ENCODING_FLOAT16, 0);
  absl::StatusOr<StereoResult> result = DecodeStereoResponse(response);
  ASSERT_TRUE(result.ok()) << result.status();
  EXPECT_EQ(cv::norm(result->disparity, disparity, cv::NORM_INF), 0);
  EXPECT_TRUE(result->confidence.empty());
  EXPECT_EQ(result->response.tag(), "x");

  EXPECT_FALSE(result->rectification.has_value());

  response.mutable_confidence()->set_width(9);
  response.mutable_confidence()->set_height(9);
  EXPECT_EQ(DecodeStereoResponse(response).status().code(), absl::StatusCode::kDataLoss);
}

TEST(DecodeStereoResponseTest, DecodesThePointCloudRightViewAndRectification) {
  v1::StereoResponse response;
  cv::Mat points(2, 3, CV_32FC3, cv::Scalar(1, 2, 3));
  points.at<cv::Vec3f>(1, 2) = cv::Vec3f(std::nanf(""), std::nanf(""), std::nanf(""));
  *response.mutable_point_cloud() = *wire::EncodeMap(points, v1::MAP_ENCODING_FLOAT32, 0);
  const cv::Mat right(2, 3, CV_32FC1, cv::Scalar(7)), consistency(2, 3, CV_32FC1, cv::Scalar(0.5));
  *response.mutable_disparity_right() = *wire::EncodeMap(right, v1::MAP_ENCODING_FLOAT16, 0);
  *response.mutable_stereo_confidence() = *wire::EncodeMap(consistency, v1::MAP_ENCODING_FLOAT32, 0);
  response.mutable_rectification()->set_width(3);
  absl::StatusOr<StereoResult> result = DecodeStereoResponse(response);
  ASSERT_TRUE(result.ok()) << result.status();
  ASSERT_EQ(result->point_cloud.type(), CV_32FC3);
  EXPECT_EQ(result->point_cloud.at<cv::Vec3f>(0, 0), cv::Vec3f(1, 2, 3));
  EXPECT_TRUE(std::isnan(result->point_cloud.at<cv::Vec3f>(1, 2)[2]));
  EXPECT_EQ(cv::norm(result->disparity_right, right, cv::NORM_INF), 0);
  EXPECT_EQ(cv::norm(result->stereo_confidence, consistency, cv::NORM_INF), 0);
  ASSERT_TRUE(result->rectification.has_value());
  EXPECT_EQ(result->rectification->width(), 3u);
}

TEST(ReadEncodedImageTest, SendsTheFileBytes) {
  const std::string path = ::testing::TempDir() + "/img.png";
  ASSERT_TRUE(cv::imwrite(path, cv::Mat(3, 3, CV_8UC3, cv::Scalar(1, 2, 3))));
  absl::StatusOr<v1::Image> image = ReadEncodedImage(path);
  ASSERT_TRUE(image.ok());
  EXPECT_EQ(image->format(), v1::PIXEL_FORMAT_ENCODED);
  EXPECT_EQ(image->data(), *ReadFileBytes(path));
  absl::StatusOr<v1::Image> missing = ReadEncodedImage("/no/such.png");
  EXPECT_EQ(missing.status().code(), absl::StatusCode::kNotFound);
  EXPECT_NE(missing.status().message().find("/no/such.png"), std::string::npos);
}

}  // namespace
}  // namespace depth::client
