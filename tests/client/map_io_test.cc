#include "client/map_io.h"

#include <cmath>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <limits>

#include <gtest/gtest.h>
#include <opencv2/core.hpp>
#include <opencv2/imgcodecs.hpp>

namespace depth::client {
namespace {

std::string TempPath(const std::string& name) {
  return (std::filesystem::path(::testing::TempDir()) / name).string();
}

cv::Mat Ramp(int rows, int cols) {
  cv::Mat m(rows, cols, CV_32FC1);
  for (int y = 0; y < rows; ++y)
    for (int x = 0; x < cols; ++x) m.at<float>(y, x) = 0.1f * x - 0.37f * y + 1e-3f * x * y;
  return m;
}

bool BitwiseEqual(const cv::Mat& a, const cv::Mat& b) {
  if (a.size() != b.size() || a.type() != b.type()) return false;
  for (int y = 0; y < a.rows; ++y)
    if (std::memcmp(a.ptr(y), b.ptr(y), a.cols * a.elemSize()) != 0) return false;
  return true;
}

TEST(PfmTest, RoundTripIsExact) {
  cv::Mat map = Ramp(7, 11);
  map.at<float>(2, 3) = std::numeric_limits<float>::infinity();
  map.at<float>(4, 5) = std::nanf("");
  const std::string path = TempPath("ramp.pfm");
  ASSERT_TRUE(WritePfm(path, map).ok());
  absl::StatusOr<cv::Mat> read = ReadPfm(path);
  ASSERT_TRUE(read.ok()) << read.status();
  EXPECT_TRUE(BitwiseEqual(map, *read));
}

TEST(PfmTest, StoresLittleEndianRowsBottomToTop) {
  cv::Mat map = (cv::Mat_<float>(2, 2) << 1.f, 2.f, 3.f, 4.f);
  const std::string path = TempPath("tiny.pfm");
  ASSERT_TRUE(WritePfm(path, map).ok());
  std::ifstream in(path, std::ios::binary);
  std::string bytes((std::istreambuf_iterator<char>(in)), std::istreambuf_iterator<char>());
  const std::string header = "Pf\n2 2\n-1\n";
  ASSERT_EQ(bytes.size(), header.size() + 16);
  EXPECT_EQ(bytes.substr(0, header.size()), header);
  float raster[4];
  std::memcpy(raster, bytes.data() + header.size(), 16);
  EXPECT_EQ(raster[0], 3.f);  // The bottom row comes first.
  EXPECT_EQ(raster[1], 4.f);
  EXPECT_EQ(raster[2], 1.f);
  EXPECT_EQ(raster[3], 2.f);
}

TEST(PfmTest, ReadsBigEndianFiles) {
  const std::string path = TempPath("big.pfm");
  {
    std::ofstream out(path, std::ios::binary);
    out << "Pf\n1 1\n1.0\n";
    const unsigned char one_and_half[] = {0x3f, 0xc0, 0x00, 0x00};  // 1.5f big-endian.
    out.write(reinterpret_cast<const char*>(one_and_half), 4);
  }
  absl::StatusOr<cv::Mat> read = ReadPfm(path);
  ASSERT_TRUE(read.ok()) << read.status();
  EXPECT_EQ(read->at<float>(0, 0), 1.5f);
}

TEST(PfmTest, ErrorsNameTheFile) {
  absl::StatusOr<cv::Mat> missing = ReadPfm("/nonexistent/x.pfm");
  EXPECT_EQ(missing.status().code(), absl::StatusCode::kNotFound);
  EXPECT_NE(missing.status().message().find("/nonexistent/x.pfm"), std::string::npos);

  const std::string path = TempPath("truncated.pfm");
  std::ofstream(path, std::ios::binary) << "Pf\n4 4\n-1\nabc";
  EXPECT_EQ(ReadPfm(path).status().code(), absl::StatusCode::kDataLoss);
  std::ofstream(path, std::ios::binary) << "PF\n1 1\n-1\n123456789012";
  EXPECT_EQ(ReadPfm(path).status().code(), absl::StatusCode::kInvalidArgument);
  EXPECT_EQ(WritePfm(path, cv::Mat(2, 2, CV_8UC1)).code(), absl::StatusCode::kInvalidArgument);
}

TEST(Png16Test, RoundTripsMultiplesOfTheScaleAndKeepsHoles) {
  cv::Mat map(3, 4, CV_32FC1);
  for (int i = 0; i < 12; ++i) map.at<float>(i / 4, i % 4) = i * 10.25f;  // 0 is a hole.
  map.at<float>(2, 3) = -5.f;
  const std::string path = TempPath("disp.png");
  ASSERT_TRUE(WritePng16(path, map).ok());
  absl::StatusOr<cv::Mat> read = ReadPng16(path);
  ASSERT_TRUE(read.ok()) << read.status();
  map.at<float>(2, 3) = 0.f;  // Negative disparity is stored as invalid.
  EXPECT_TRUE(BitwiseEqual(map, *read));
}

TEST(Png16Test, ReadRejectsEightBitImages) {
  const std::string path = TempPath("gray8.png");
  ASSERT_TRUE(cv::imwrite(path, cv::Mat(2, 2, CV_8UC1, cv::Scalar(7))));
  EXPECT_EQ(ReadPng16(path).status().code(), absl::StatusCode::kDataLoss);
}

TEST(ColorizeTest, BlacksOutInvalidPixelsAndSpansTheColormap) {
  const cv::Mat map = (cv::Mat_<float>(1, 4) << 0.f, 1.f, 5.f, NAN);
  const cv::Mat color = Colorize(map, {});
  ASSERT_EQ(color.type(), CV_8UC3);
  EXPECT_EQ(color.at<cv::Vec3b>(0, 0), cv::Vec3b(0, 0, 0));
  EXPECT_EQ(color.at<cv::Vec3b>(0, 3), cv::Vec3b(0, 0, 0));
  EXPECT_NE(color.at<cv::Vec3b>(0, 1), color.at<cv::Vec3b>(0, 2));

  ColorizeOptions mono;
  mono.nonpositive_invalid = false;
  EXPECT_NE(Colorize(map, mono).at<cv::Vec3b>(0, 0), cv::Vec3b(0, 0, 0));
}

TEST(ColorizeTest, FixedRangeGivesTheSameColourInEveryFrame) {
  ColorizeOptions fixed;
  fixed.min_value = 0.f;
  fixed.max_value = 64.f;
  const cv::Mat frame1 = (cv::Mat_<float>(1, 3) << 10.f, 20.f, 20.f);
  const cv::Mat frame2 = (cv::Mat_<float>(1, 3) << 10.f, 20.f, 60.f);
  EXPECT_EQ(Colorize(frame1, fixed).at<cv::Vec3b>(0, 1), Colorize(frame2, fixed).at<cv::Vec3b>(0, 1));
  // Automatic ranges follow each frame's extent, so the same value changes colour.
  EXPECT_NE(Colorize(frame1).at<cv::Vec3b>(0, 1), Colorize(frame2).at<cv::Vec3b>(0, 1));
}

}  // namespace
}  // namespace depth::client
