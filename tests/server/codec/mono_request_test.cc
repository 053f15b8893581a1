#include "server/codec/mono_request.h"

#include <gtest/gtest.h>

#include <cmath>
#include <string>

namespace depth::server {
namespace {

depth::v1::MonoRequest GrayRequest() {
  depth::v1::MonoRequest request;
  depth::v1::Image* image = request.mutable_image();
  image->set_format(depth::v1::PIXEL_FORMAT_GRAY8);
  image->set_width(8);
  image->set_height(6);
  image->set_data(std::string(48, '\x40'));
  return request;
}

TEST(PrepareMonoTest, Png16ScaleIsCheckedAsOnTheStereoPath) {
  depth::v1::MonoRequest request = GrayRequest();
  request.set_png16_scale(100);
  EXPECT_TRUE(PrepareMono(request, {}).ok());
  for (float bad : {-1.0f, float(INFINITY), std::nanf("")}) {
    request.set_png16_scale(bad);
    const absl::Status s = PrepareMono(request, {}).status();
    EXPECT_EQ(s.code(), absl::StatusCode::kInvalidArgument) << bad;
    EXPECT_EQ(s.message(), "png16_scale: must be finite and >= 0") << bad;
  }
}

}  // namespace
}  // namespace depth::server
