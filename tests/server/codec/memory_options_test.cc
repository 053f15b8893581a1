// The memory knobs of StereoOptions (vol_downsample, inference_scale,
// allow_downscale) into the job, and the scale that ran into the response.
#include <gtest/gtest.h>

#include <cmath>
#include <limits>
#include <string>

#include "absl/strings/match.h"
#include "server/codec/stereo_request.h"

namespace depth::server {
namespace {

using depth::v1::StereoOptions;

void ExpectInvalid(const absl::Status& s, const std::string& field) {
  EXPECT_EQ(s.code(), absl::StatusCode::kInvalidArgument) << s;
  EXPECT_TRUE(absl::StartsWith(s.message(), field)) << s << " does not start with " << field;
}

TEST(MemoryOptionsTest, VolDownsampleDefaultsToTheServersAndIsBounded) {
  RequestLimits limits;
  limits.default_vol_downsample = 2;
  StereoJob job;
  ASSERT_TRUE(ApplyMemoryOptions(StereoOptions(), limits, &job).ok());
  EXPECT_EQ(job.input.vol_downsample, 2);
  StereoOptions options;
  options.set_vol_downsample(0);  // set explicitly: overrides the default
  ASSERT_TRUE(ApplyMemoryOptions(options, limits, &job).ok());
  EXPECT_EQ(job.input.vol_downsample, 0);
  options.set_vol_downsample(limits.max_vol_downsample + 1);
  ExpectInvalid(ApplyMemoryOptions(options, limits, &job), "options.vol_downsample");
}

TEST(MemoryOptionsTest, InferenceScaleIsZeroOrFiniteAndAtLeastOne) {
  const RequestLimits limits;
  StereoJob job;
  for (float ok : {0.0f, 1.0f, 1.5f, 4.0f}) {
    StereoOptions options;
    options.set_inference_scale(ok);
    options.set_allow_downscale(true);
    ASSERT_TRUE(ApplyMemoryOptions(options, limits, &job).ok()) << ok;
    EXPECT_EQ(job.inference_scale, ok);
    EXPECT_TRUE(job.allow_downscale);
  }
  for (float bad : {0.5f, -1.0f, std::numeric_limits<float>::infinity(),
                    std::numeric_limits<float>::quiet_NaN()}) {
    StereoOptions options;
    options.set_inference_scale(bad);
    ExpectInvalid(ApplyMemoryOptions(options, limits, &job), "options.inference_scale");
  }
}

TEST(MemoryOptionsTest, TheResponseSaysWhichScaleRan) {
  StereoJobResult result;
  result.inference_scale = 2.5f;
  depth::v1::StereoResponse response;
  ASSERT_TRUE(FillStereoResponse(result, ResponsePlan{}, &response).ok());
  EXPECT_EQ(response.inference_scale(), 2.5f);
}

}  // namespace
}  // namespace depth::server
