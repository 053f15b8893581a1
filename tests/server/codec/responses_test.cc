#include "server/codec/responses.h"

#include <gtest/gtest.h>

#include <opencv2/core.hpp>

#include "absl/strings/match.h"

namespace depth::server {
namespace {

TEST(AddTimingsTest, AddsEveryStageWithItsWeight) {
  depth::v1::Timings t;
  t.set_decode_ms(1);
  t.set_queue_ms(2);
  t.set_vfm_ms(3);
  t.set_stereo_ms(4);
  t.set_encode_ms(5);
  t.set_total_ms(15);
  depth::v1::Timings sum;
  AddTimings(t, 1, &sum);
  AddTimings(t, 1, &sum);
  depth::v1::Timings mean;
  AddTimings(sum, 0.5, &mean);
  EXPECT_EQ(sum.total_ms(), 30);
  EXPECT_EQ(sum.vfm_ms(), 6);
  EXPECT_EQ(mean.decode_ms(), 1);
  EXPECT_EQ(mean.encode_ms(), 5);
  EXPECT_EQ(mean.total_ms(), 15);
}

TEST(CompleteStereoResponseTest, RestoresTheRequestSizeAndTimesOnTheGivenClock) {
  StereoJobResult result;
  result.full_size = cv::Size(16, 8);
  result.inference_scale = 2;
  result.output.disparity = cv::Mat(4, 8, CV_32F, cv::Scalar(3));
  result.output.confidence = cv::Mat(4, 8, CV_32F, cv::Scalar(0.5));
  result.stereo_ms = 7;
  ResponsePlan plan;
  plan.disparity = plan.confidence = true;
  FakeClock clock;
  const CallTimes times{clock.Now() - absl::Milliseconds(20), 2};
  depth::v1::StereoResponse response;
  ASSERT_TRUE(CompleteStereoResponse(result, plan, times, depth::v1::ServerInfo(), clock, &response)
                  .ok());
  EXPECT_EQ(response.disparity().width(), 16u);
  EXPECT_EQ(response.disparity().height(), 8u);
  // Disparities in pixels scale with the image; confidences do not.
  EXPECT_EQ(result.output.disparity.at<float>(3, 10), 6);
  EXPECT_EQ(result.output.confidence.at<float>(3, 10), 0.5);
  EXPECT_EQ(response.timings().total_ms(), 20);
  EXPECT_EQ(response.timings().encode_ms(), 0);
  EXPECT_EQ(response.timings().decode_ms(), 2);
  EXPECT_EQ(response.timings().stereo_ms(), 7);
}

TEST(CompleteResponseTest, EncoderFailuresAreInternalNamingTheMapOnBothPaths) {
  FakeClock clock;
  const CallTimes times{clock.Now(), 0};
  StereoJobResult stereo;
  stereo.full_size = cv::Size(8, 4);
  stereo.output.disparity = cv::Mat(4, 8, CV_8U, cv::Scalar(1));  // not a float map
  ResponsePlan plan;
  plan.disparity = true;
  depth::v1::StereoResponse stereo_response;
  const absl::Status s =
      CompleteStereoResponse(stereo, plan, times, depth::v1::ServerInfo(), clock, &stereo_response);
  EXPECT_EQ(s.code(), absl::StatusCode::kInternal) << s;
  EXPECT_TRUE(absl::StartsWith(s.message(), "encoding disparity: ")) << s;

  MonoJobResult mono;
  mono.mono = cv::Mat(4, 8, CV_8U, cv::Scalar(1));
  depth::v1::MonoResponse mono_response;
  const absl::Status m = CompleteMonoResponse(mono, depth::v1::MAP_ENCODING_FLOAT32, 0, times,
                                              depth::v1::ServerInfo(), clock, &mono_response);
  EXPECT_EQ(m.code(), absl::StatusCode::kInternal) << m;
  EXPECT_TRUE(absl::StartsWith(m.message(), "encoding mono: ")) << m;
}

}  // namespace
}  // namespace depth::server
