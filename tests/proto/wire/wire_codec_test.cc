#include "proto/wire/image_codec.h"
#include "proto/wire/map_codec.h"

#include <cstring>
#include <limits>
#include <vector>

#include <gtest/gtest.h>
#include <opencv2/core.hpp>
#include <opencv2/imgcodecs.hpp>

#include "tests/support/aloe.h"


namespace depth::wire {
namespace {

TEST(EncodeImageTest, SendsBgrMatsAsPackedRgb) {
  cv::Mat bgr(2, 3, CV_8UC3);
  for (int i = 0; i < 6; ++i) bgr.at<cv::Vec3b>(i / 3, i % 3) = cv::Vec3b(i, 100 + i, 200 + i);
  // A view with a row stride larger than its width must still be packed.
  cv::Mat wide(2, 5, CV_8UC3, cv::Scalar::all(9));
  bgr.copyTo(wide.colRange(0, 3));
  absl::StatusOr<v1::Image> image = EncodeImage(wide.colRange(0, 3));
  ASSERT_TRUE(image.ok()) << image.status();
  EXPECT_EQ(image->format(), v1::PIXEL_FORMAT_RGB8);
  EXPECT_EQ(image->width(), 3u);
  EXPECT_EQ(image->height(), 2u);
  ASSERT_EQ(image->data().size(), 18u);
  for (int i = 0; i < 6; ++i) {
    EXPECT_EQ(uint8_t(image->data()[3 * i + 0]), 200 + i);
    EXPECT_EQ(uint8_t(image->data()[3 * i + 1]), 100 + i);
    EXPECT_EQ(uint8_t(image->data()[3 * i + 2]), i);
  }
}

TEST(EncodeImageTest, SendsGrayAsGray8AndDropsAlpha) {
  const cv::Mat gray(4, 4, CV_8UC1, cv::Scalar(42));
  absl::StatusOr<v1::Image> g = EncodeImage(gray);
  ASSERT_TRUE(g.ok());
  EXPECT_EQ(g->format(), v1::PIXEL_FORMAT_GRAY8);
  EXPECT_EQ(g->data(), std::string(16, char(42)));

  const cv::Mat bgra(1, 1, CV_8UC4, cv::Scalar(1, 2, 3, 4));
  absl::StatusOr<v1::Image> rgb = EncodeImage(bgra);
  ASSERT_TRUE(rgb.ok());
  EXPECT_EQ(rgb->data(), std::string("\x03\x02\x01", 3));
}

TEST(EncodeImageTest, RejectsOtherTypes) {
  EXPECT_EQ(EncodeImage(cv::Mat()).status().code(), absl::StatusCode::kInvalidArgument);
  EXPECT_EQ(EncodeImage(cv::Mat(2, 2, CV_32FC3)).status().code(),
            absl::StatusCode::kInvalidArgument);
}

TEST(DecodeMapTest, DecodesFloat16Payloads) {
  v1::Map map;
  map.set_width(3);
  map.set_height(1);
  map.set_encoding(v1::MAP_ENCODING_FLOAT16);
  const uint16_t halves[] = {0x3C00, 0xC000, 0x3555};  // 1, -2, ~1/3.
  map.set_data(reinterpret_cast<const char*>(halves), sizeof(halves));
  absl::StatusOr<cv::Mat> decoded = DecodeMap(map);
  ASSERT_TRUE(decoded.ok()) << decoded.status();
  ASSERT_EQ(decoded->type(), CV_32FC1);
  EXPECT_EQ(decoded->at<float>(0, 0), 1.f);
  EXPECT_EQ(decoded->at<float>(0, 1), -2.f);
  EXPECT_NEAR(decoded->at<float>(0, 2), 1.f / 3, 1e-3);
}

TEST(DecodeMapTest, DecodesPng16WithItsScale) {
  const cv::Mat stored = (cv::Mat_<uint16_t>(1, 3) << 0, 100, 65535);
  std::vector<uint8_t> png;
  ASSERT_TRUE(cv::imencode(".png", stored, png));
  v1::Map map;
  map.set_width(3);
  map.set_height(1);
  map.set_encoding(v1::MAP_ENCODING_PNG16);
  map.set_scale(100);
  map.set_data(png.data(), png.size());
  absl::StatusOr<cv::Mat> decoded = DecodeMap(map);
  ASSERT_TRUE(decoded.ok()) << decoded.status();
  EXPECT_EQ(decoded->at<float>(0, 0), 0.f);
  EXPECT_EQ(decoded->at<float>(0, 1), 1.f);
  EXPECT_FLOAT_EQ(decoded->at<float>(0, 2), 655.35f);
}

TEST(DecodeMapTest, EmptyMapMeansNotReturned) {
  absl::StatusOr<cv::Mat> decoded = DecodeMap(v1::Map());
  ASSERT_TRUE(decoded.ok());
  EXPECT_TRUE(decoded->empty());
}

TEST(DecodeMapTest, RejectsPayloadsOfTheWrongSize) {
  v1::Map map;
  map.set_width(4);
  map.set_height(4);
  map.set_data(std::string(12, '\0'));
  EXPECT_EQ(DecodeMap(map).status().code(), absl::StatusCode::kDataLoss);
  map.set_encoding(v1::MAP_ENCODING_PNG16);
  EXPECT_EQ(DecodeMap(map).status().code(), absl::StatusCode::kDataLoss);
}

TEST(EncodeMapTest, EveryEncodingDecodesBack) {
  cv::Mat map(5, 7, CV_32FC1);
  for (int i = 0; i < 35; ++i) map.at<float>(i / 7, i % 7) = 0.5f * i;  // Exact in all three.
  for (v1::MapEncoding encoding :
       {v1::MAP_ENCODING_FLOAT32, v1::MAP_ENCODING_FLOAT16, v1::MAP_ENCODING_PNG16}) {
    absl::StatusOr<v1::Map> wire = EncodeMap(map, encoding, 0);
    ASSERT_TRUE(wire.ok());
    EXPECT_EQ(wire->scale(), encoding == v1::MAP_ENCODING_PNG16 ? 256.f : 1.f);
    absl::StatusOr<cv::Mat> decoded = DecodeMap(*wire);
    ASSERT_TRUE(decoded.ok()) << decoded.status();
    EXPECT_EQ(cv::norm(*decoded, map, cv::NORM_INF), 0.0) << v1::MapEncoding_Name(encoding);
  }
}

TEST(EncodeMonoMapTest, PacksFloats) {
  const cv::Mat mono = (cv::Mat_<float>(1, 2) << 0.25f, 1.f);
  absl::StatusOr<v1::MonoMap> wire = EncodeMonoMap(mono);
  ASSERT_TRUE(wire.ok());
  float values[2];
  ASSERT_EQ(wire->data().size(), sizeof(values));
  std::memcpy(values, wire->data().data(), sizeof(values));
  EXPECT_EQ(values[0], 0.25f);
  EXPECT_EQ(values[1], 1.f);
  EXPECT_EQ(EncodeMonoMap(cv::Mat(1, 1, CV_8UC1)).status().code(),
            absl::StatusCode::kInvalidArgument);
}

TEST(Png16Test, QuantizeRoundsAndOutOfRangeIsInvalid) {
  const cv::Mat map =
      (cv::Mat_<float>(1, 7) << 1.0f / 512, 1000.f, NAN, 0.75f, 65535.f / 256, 255.999f, INFINITY);
  const cv::Mat stored = QuantizePng16(map, 256);
  EXPECT_EQ(stored.at<uint16_t>(0, 0), 1);  // 0.5 rounds away from zero.
  EXPECT_EQ(stored.at<uint16_t>(0, 1), 0);  // 256000: beyond the format, invalid
  EXPECT_EQ(stored.at<uint16_t>(0, 2), 0);
  EXPECT_EQ(stored.at<uint16_t>(0, 3), 192);
  EXPECT_EQ(stored.at<uint16_t>(0, 4), 65535);  // the largest storable value
  EXPECT_EQ(stored.at<uint16_t>(0, 5), 0);      // rounds to 65536
  EXPECT_EQ(stored.at<uint16_t>(0, 6), 0);
}

TEST(Png16Test, AloeAtScale512HasNoSaturatedPixel) {
  testing::AloePair aloe;
  if (!testing::LoadAloe(&aloe)) GTEST_SKIP() << "opencv-doc's Aloe pair is not installed";
  cv::Mat disparity;
  aloe.ground_truth.convertTo(disparity, CV_32F);
  absl::StatusOr<v1::Map> map = EncodeMap(disparity, v1::MAP_ENCODING_PNG16, 512);
  ASSERT_TRUE(map.ok()) << map.status();
  absl::StatusOr<cv::Mat> back = DecodeMap(*map);
  ASSERT_TRUE(back.ok()) << back.status();
  const cv::Mat stored = QuantizePng16(disparity, 512);
  int out_of_range = 0;
  for (int i = 0; i < int(disparity.total()); ++i) {
    const float d = disparity.at<float>(i);
    ASSERT_NE(stored.at<uint16_t>(i), 65535) << i;
    if (d * 512 > 65535) {
      ++out_of_range;
      EXPECT_EQ(back->at<float>(i), 0.f) << i;
    } else {
      EXPECT_EQ(back->at<float>(i), d) << i;  // whole pixels: exact at 1/512
    }
  }
  RecordProperty("aloe_gt_out_of_range_pixels", std::to_string(out_of_range));
  EXPECT_GT(out_of_range, 0);  // Aloe's near leaves exceed 128 px.
}

TEST(DecodeMonoMapTest, MonoMapsAreCheckedForSizeAndFiniteness) {
  depth::v1::MonoMap map;
  map.set_width(2);
  map.set_height(2);
  std::vector<float> values = {0.f, 0.5f, 1.f, 0.25f};
  map.set_data(std::string(reinterpret_cast<const char*>(values.data()), 16));
  absl::StatusOr<cv::Mat> ok = DecodeMonoMap(map, "mono_left", 2, 2);
  ASSERT_TRUE(ok.ok());
  EXPECT_FLOAT_EQ(ok->at<float>(1, 1), 0.25f);
  EXPECT_EQ(DecodeMonoMap(map, "mono_left", 3, 2).status().code(),
            absl::StatusCode::kInvalidArgument);
  values[2] = std::numeric_limits<float>::quiet_NaN();
  map.set_data(std::string(reinterpret_cast<const char*>(values.data()), 16));
  absl::Status nan = DecodeMonoMap(map, "mono_right", 2, 2).status();
  EXPECT_NE(nan.message().find("NaN"), absl::string_view::npos);
  map.set_data(std::string(12, '\0'));
  EXPECT_NE(DecodeMonoMap(map, "mono_left", 2, 2).status().message().find("mono_left.data"),
            absl::string_view::npos);
}

}  // namespace
}  // namespace depth::wire
