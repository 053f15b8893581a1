#include "server/codec/image_decoding.h"

#include <gtest/gtest.h>

#include <cstring>
#include <vector>

#include <opencv2/core.hpp>
#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>

#include "tests/server/codec/exif_jpeg.h"
#include "tests/support/jpeg_scan_bomb.h"

namespace depth::server {
namespace {

using depth::v1::Image;

std::string Encode(const cv::Mat& bgr, const std::string& ext) {
  std::vector<unsigned char> buf;
  EXPECT_TRUE(cv::imencode(ext, bgr, buf));
  return std::string(buf.begin(), buf.end());
}

cv::Mat TestPattern(int w, int h) {
  cv::Mat m(h, w, CV_8UC3);
  for (int y = 0; y < h; ++y)
    for (int x = 0; x < w; ++x) m.at<cv::Vec3b>(y, x) = cv::Vec3b(uchar(x), uchar(y), uchar(x + y));
  return m;
}

Image Encoded(const std::string& bytes) {
  Image image;
  image.set_format(depth::v1::PIXEL_FORMAT_ENCODED);
  image.set_data(bytes);
  return image;
}

absl::StatusCode CodeOf(const Image& image, ImageLimits limits = {}) {
  return DecodeImage(image, "left", limits).status().code();
}

TEST(ImageDecodingTest, DecodesPngToRgb) {
  const cv::Mat bgr = TestPattern(31, 33);
  absl::StatusOr<cv::Mat> rgb = DecodeImage(Encoded(Encode(bgr, ".png")), "left", {});
  ASSERT_TRUE(rgb.ok()) << rgb.status();
  ASSERT_EQ(rgb->type(), CV_8UC3);
  ASSERT_EQ(rgb->size(), bgr.size());
  const cv::Vec3b in = bgr.at<cv::Vec3b>(5, 7), out = rgb->at<cv::Vec3b>(5, 7);
  EXPECT_EQ(out[0], in[2]);
  EXPECT_EQ(out[2], in[0]);
}

TEST(ImageDecodingTest, KeepGrayLeavesGrayFilesSingleChannel) {
  cv::Mat gray8(6, 9, CV_8UC1), gray16(6, 9, CV_16UC1);
  cv::randu(gray8, 0, 255);
  cv::randu(gray16, 0, 65535);
  const cv::Mat colour = TestPattern(9, 6);
  for (const char* ext : {".png", ".jpg"}) {
    absl::StatusOr<cv::Mat> kept =
        DecodeImage(Encoded(Encode(gray8, ext)), "left", {}, GrayHandling::kKeepGray);
    ASSERT_TRUE(kept.ok()) << ext << " " << kept.status();
    EXPECT_EQ(kept->type(), CV_8UC1) << ext;
    // The default replicates gray to RGB; colour decodes the same either way.
    EXPECT_EQ(DecodeImage(Encoded(Encode(gray8, ext)), "left", {})->type(), CV_8UC3) << ext;
    const cv::Mat a = *DecodeImage(Encoded(Encode(colour, ext)), "left", {});
    const cv::Mat b = *DecodeImage(Encoded(Encode(colour, ext)), "left", {}, GrayHandling::kKeepGray);
    EXPECT_EQ(cv::norm(a, b, cv::NORM_INF), 0.0) << ext;
  }
  absl::StatusOr<cv::Mat> kept16 =
      DecodeImage(Encoded(Encode(gray16, ".png")), "left", {}, GrayHandling::kKeepGray);
  ASSERT_TRUE(kept16.ok()) << kept16.status();
  ASSERT_EQ(kept16->type(), CV_16UC1);
  EXPECT_EQ(cv::norm(*kept16, gray16, cv::NORM_INF), 0.0);
  // 16-bit colour: the same 8-bit RGB as the default path.
  cv::Mat colour16;
  colour.convertTo(colour16, CV_16U, 257);
  const cv::Mat c16 = *DecodeImage(Encoded(Encode(colour16, ".png")), "left", {}, GrayHandling::kKeepGray);
  EXPECT_EQ(c16.type(), CV_8UC3);
  EXPECT_EQ(cv::norm(c16, *DecodeImage(Encoded(Encode(colour16, ".png")), "left", {}), cv::NORM_INF), 0.0);
  // GRAY8 raw images.
  Image raw;
  raw.set_format(depth::v1::PIXEL_FORMAT_GRAY8);
  raw.set_width(9);
  raw.set_height(6);
  raw.set_data(std::string(54, '\x11'));
  EXPECT_EQ(DecodeImage(raw, "left", {}, GrayHandling::kKeepGray)->type(), CV_8UC1);
  EXPECT_EQ(DecodeImage(raw, "left", {})->type(), CV_8UC3);
}

TEST(ImageDecodingTest, PeeksJpegAndPngSizes) {
  const cv::Mat bgr = TestPattern(40, 24);
  for (const char* ext : {".png", ".jpg"}) {
    absl::StatusOr<EncodedSize> size = PeekEncodedSize(Encode(bgr, ext), "left.data");
    ASSERT_TRUE(size.ok()) << ext << " " << size.status();
    EXPECT_EQ(size->width, 40);
    EXPECT_EQ(size->height, 24);
  }
}

TEST(ImageDecodingTest, RawRgbWithStrideAndGray) {
  Image image;
  image.set_format(depth::v1::PIXEL_FORMAT_RGB8);
  image.set_width(3);
  image.set_height(2);
  image.set_stride(12);
  std::string data(24, '\0');
  data[12] = 9;  // row 1, pixel 0, R
  image.set_data(data);
  absl::StatusOr<cv::Mat> rgb = DecodeImage(image, "left", {});
  ASSERT_TRUE(rgb.ok()) << rgb.status();
  EXPECT_EQ(rgb->at<cv::Vec3b>(1, 0)[0], 9);

  image.set_format(depth::v1::PIXEL_FORMAT_GRAY8);
  image.set_stride(0);
  image.set_data(std::string(6, '\x05'));
  absl::StatusOr<cv::Mat> gray = DecodeImage(image, "left", {});
  ASSERT_TRUE(gray.ok()) << gray.status();
  EXPECT_EQ(gray->at<cv::Vec3b>(1, 2), cv::Vec3b(5, 5, 5));
}

TEST(ImageDecodingTest, RejectsBadInputNamingTheField) {
  const std::string png = Encode(TestPattern(16, 16), ".png");
  EXPECT_EQ(CodeOf(Encoded(png.substr(0, png.size() / 2))), absl::StatusCode::kInvalidArgument);
  EXPECT_EQ(CodeOf(Encoded("not an image at all")), absl::StatusCode::kInvalidArgument);
  EXPECT_EQ(CodeOf(Encoded("")), absl::StatusCode::kInvalidArgument);
  const std::string jpg = Encode(TestPattern(16, 16), ".jpg");
  EXPECT_EQ(CodeOf(Encoded(jpg.substr(0, 20))), absl::StatusCode::kInvalidArgument);
  // Cut inside the scan: the header is whole, the end-of-image marker is gone.
  EXPECT_NE(DecodeImage(Encoded(jpg.substr(0, jpg.size() - 10)), "left", {}).status().message().find(
                "end-of-image"),
            absl::string_view::npos);

  Image raw;
  raw.set_format(depth::v1::PIXEL_FORMAT_RGB8);
  raw.set_width(4);
  raw.set_height(4);
  raw.set_data(std::string(47, '\0'));
  absl::Status wrong_length = DecodeImage(raw, "right", {}).status();
  EXPECT_EQ(wrong_length.code(), absl::StatusCode::kInvalidArgument);
  EXPECT_NE(wrong_length.message().find("right.data"), absl::string_view::npos);
  raw.set_stride(5);
  EXPECT_NE(DecodeImage(raw, "right", {}).status().message().find("right.stride"),
            absl::string_view::npos);
  raw.set_width(0);
  EXPECT_EQ(CodeOf(raw), absl::StatusCode::kInvalidArgument);
  raw.set_format(static_cast<depth::v1::PixelFormat>(42));
  EXPECT_NE(DecodeImage(raw, "left", {}).status().message().find("left.format"),
            absl::string_view::npos);
}

TEST(ImageDecodingTest, RejectsDecompressionBombFromTheHeader) {
  std::string png = Encode(TestPattern(8, 8), ".png");
  // Rewrite IHDR to claim 50000 x 50000 (CRC left stale: never decoded).
  const unsigned char dims[8] = {0, 0, 0xC3, 0x50, 0, 0, 0xC3, 0x50};
  std::memcpy(&png[16], dims, 8);
  absl::Status s = DecodeImage(Encoded(png), "left", {}).status();
  EXPECT_EQ(s.code(), absl::StatusCode::kInvalidArgument);
  EXPECT_NE(s.message().find("max_pixels"), absl::string_view::npos);

  ImageLimits tight;
  tight.max_pixels = 100;
  EXPECT_EQ(CodeOf(Encoded(Encode(TestPattern(11, 10), ".png")), tight),
            absl::StatusCode::kInvalidArgument);
}

TEST(ImageDecodingTest, ExifOrientationIsAppliedUnlessIgnored) {
  const cv::Mat bgr = TestPattern(40, 24);
  const std::string plain = Encode(bgr, ".jpg");
  absl::StatusOr<cv::Mat> upright = DecodeImage(Encoded(plain), "left", {});
  ASSERT_TRUE(upright.ok()) << upright.status();
  const Image rotated = Encoded(testing::WithExifOrientation(plain, 3));
  absl::StatusOr<cv::Mat> applied = DecodeImage(rotated, "left", {});
  ASSERT_TRUE(applied.ok()) << applied.status();
  cv::Mat turned;
  cv::rotate(*upright, turned, cv::ROTATE_180);
  EXPECT_EQ(cv::norm(*applied, turned, cv::NORM_INF), 0);
  for (GrayHandling gray : {GrayHandling::kReplicateToRgb, GrayHandling::kKeepGray}) {
    absl::StatusOr<cv::Mat> ignored =
        DecodeImage(rotated, "left", {}, gray, ExifOrientation::kIgnore);
    ASSERT_TRUE(ignored.ok()) << ignored.status();
    EXPECT_EQ(cv::norm(*ignored, *upright, cv::NORM_INF), 0);
  }
  // A quarter turn changes the size: ignored, the sensor's size stays.
  absl::StatusOr<cv::Mat> quarter = DecodeImage(Encoded(testing::WithExifOrientation(plain, 6)), "left",
                                                {}, GrayHandling::kKeepGray, ExifOrientation::kIgnore);
  ASSERT_TRUE(quarter.ok()) << quarter.status();
  EXPECT_EQ(quarter->size(), bgr.size());
}

TEST(ImageDecodingTest, SixteenBitColourKeepsTheColourPathsHighBytes) {
  cv::Mat colour16(7, 9, CV_16UC3);
  cv::randu(colour16, 0, 65535);
  const std::string png = Encode(colour16, ".png");
  const cv::Mat kept = *DecodeImage(Encoded(png), "left", {}, GrayHandling::kKeepGray);
  cv::Mat reference = cv::imdecode(std::vector<uchar>(png.begin(), png.end()), cv::IMREAD_COLOR);
  cv::cvtColor(reference, reference, cv::COLOR_BGR2RGB);
  ASSERT_EQ(kept.type(), CV_8UC3);
  EXPECT_EQ(cv::norm(kept, reference, cv::NORM_INF), 0.0);
}

TEST(ImageDecodingTest, JpegWithTooManyScansIsRefusedNamingLimitAndCount) {
  cv::Mat gray(64, 64, CV_8UC1);
  cv::randu(gray, 0, 255);
  const std::string progressive = depth::testing::ProgressiveJpeg(gray);
  ASSERT_TRUE(DecodeImage(Encoded(progressive), "left", {}).ok());

  const std::string bomb = depth::testing::JpegScanBomb(gray, 3000);
  ASSERT_FALSE(bomb.empty());
  absl::Status s = DecodeImage(Encoded(bomb), "left", {}).status();
  EXPECT_EQ(s.code(), absl::StatusCode::kInvalidArgument);
  // libjpeg's progressive gray file has 6 scans.
  EXPECT_NE(s.message().find("left.data: JPEG with 3006 scans exceeds max_jpeg_scans 64"),
            absl::string_view::npos)
      << s.message();

  // The limit is inclusive: a baseline file is one scan.
  ImageLimits one_scan;
  one_scan.max_jpeg_scans = 1;
  EXPECT_TRUE(DecodeImage(Encoded(Encode(TestPattern(16, 16), ".jpg")), "left", one_scan).ok());
  EXPECT_EQ(CodeOf(Encoded(progressive), one_scan), absl::StatusCode::kInvalidArgument);
}

}  // namespace
}  // namespace depth::server
