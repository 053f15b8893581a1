#include "proto/wire/map_codec.h"

#include <gtest/gtest.h>

#include <cstring>
#include <vector>

#include <opencv2/imgcodecs.hpp>

namespace depth::wire {
namespace {

cv::Mat Ramp() {
  cv::Mat m(3, 4, CV_32F);
  for (int i = 0; i < 12; ++i) m.at<float>(i / 4, i % 4) = 0.5f * float(i) + 0.125f;
  return m;
}

TEST(RawMapBytesTest, KnownBeforeComputeForRawEncodingsOnly) {
  EXPECT_EQ(RawMapBytes(depth::v1::MAP_ENCODING_FLOAT32, 3, 2), 24);
  EXPECT_EQ(RawMapBytes(depth::v1::MAP_ENCODING_UNSPECIFIED, 3, 2), 24);
  EXPECT_EQ(RawMapBytes(depth::v1::MAP_ENCODING_FLOAT16, 3, 2), 12);
  EXPECT_EQ(RawMapBytes(depth::v1::MAP_ENCODING_PNG16, 3, 2), std::nullopt);
}

TEST(MapEncodingTest, Float32IsExact) {
  absl::StatusOr<depth::v1::Map> encoded = EncodeMap(Ramp(), depth::v1::MAP_ENCODING_UNSPECIFIED, 0);
  ASSERT_TRUE(encoded.ok());
  const depth::v1::Map& out = *encoded;
  EXPECT_EQ(out.encoding(), depth::v1::MAP_ENCODING_FLOAT32);
  ASSERT_EQ(out.data().size(), 12 * sizeof(float));
  cv::Mat back(3, 4, CV_32F);
  std::memcpy(back.data, out.data().data(), out.data().size());
  EXPECT_EQ(cv::norm(back, Ramp(), cv::NORM_INF), 0.0);
}

TEST(MapEncodingTest, Float16RoundTripsWithinHalfPrecision) {
  absl::StatusOr<depth::v1::Map> encoded = EncodeMap(Ramp(), depth::v1::MAP_ENCODING_FLOAT16, 0);
  ASSERT_TRUE(encoded.ok());
  const depth::v1::Map& out = *encoded;
  ASSERT_EQ(out.data().size(), 24u);
  cv::Mat half(3, 4, CV_16F), back;
  std::memcpy(half.data, out.data().data(), 24);
  half.convertTo(back, CV_32F);
  EXPECT_LT(cv::norm(back, Ramp(), cv::NORM_INF), 6e-3);
}

TEST(MapEncodingTest, Png16StatesItsScale) {
  absl::StatusOr<depth::v1::Map> encoded = EncodeMap(Ramp(), depth::v1::MAP_ENCODING_PNG16, 0);
  ASSERT_TRUE(encoded.ok());
  const depth::v1::Map& out = *encoded;
  EXPECT_EQ(out.scale(), 256.0f);
  const std::vector<unsigned char> bytes(out.data().begin(), out.data().end());
  cv::Mat png = cv::imdecode(bytes, cv::IMREAD_UNCHANGED);
  ASSERT_EQ(png.type(), CV_16UC1);
  EXPECT_EQ(png.at<uint16_t>(2, 3), uint16_t((0.5f * 11 + 0.125f) * 256));
}

}  // namespace
}  // namespace depth::wire
