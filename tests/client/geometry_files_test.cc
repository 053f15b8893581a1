// points.ply, depth_mm.png and the left view's colours in the maps' frame.
#include <cmath>
#include <cstring>
#include <fstream>
#include <sstream>

#include <gtest/gtest.h>
#include <opencv2/calib3d.hpp>
#include <opencv2/core.hpp>
#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>

#include "client/calibration_files.h"
#include "client/file_bytes.h"
#include "client/left_view_colors.h"
#include "client/map_io.h"
#include "client/point_cloud_io.h"
#include "proto/wire/image_codec.h"

namespace depth::client {
namespace {

std::string Temp(const std::string& name) { return ::testing::TempDir() + "/" + name; }

TEST(WritePointCloudPlyTest, BinaryLittleEndianValidPointsWithRgbColours) {
  cv::Mat points(2, 3, CV_32FC3, cv::Scalar::all(std::nanf("")));
  points.at<cv::Vec3f>(0, 1) = {1.5f, -2.f, 3.25f};
  points.at<cv::Vec3f>(1, 2) = {0.f, 0.5f, 10.f};
  points.at<cv::Vec3f>(1, 0) = {1.f, std::nanf(""), 2.f};  // Any NaN: invalid.
  cv::Mat colors(2, 3, CV_8UC3, cv::Scalar(0, 0, 0));
  colors.at<cv::Vec3b>(0, 1) = {10, 20, 30};  // BGR
  colors.at<cv::Vec3b>(1, 2) = {1, 2, 3};
  const std::string path = Temp("cloud.ply");
  absl::StatusOr<int64_t> written = WritePointCloudPly(path, points, colors);
  ASSERT_TRUE(written.ok()) << written.status();
  EXPECT_EQ(*written, 2);

  const std::string bytes = *ReadFileBytes(path);
  const std::string header =
      "ply\nformat binary_little_endian 1.0\nelement vertex 2\nproperty float x\n"
      "property float y\nproperty float z\nproperty uchar red\nproperty uchar green\n"
      "property uchar blue\nend_header\n";
  ASSERT_EQ(bytes.substr(0, header.size()), header);
  ASSERT_EQ(bytes.size(), header.size() + 2 * 15);
  const char* vertex = bytes.data() + header.size();
  float xyz[3];
  std::memcpy(xyz, vertex, sizeof(xyz));
  EXPECT_EQ(xyz[0], 1.5f);
  EXPECT_EQ(xyz[1], -2.f);
  EXPECT_EQ(xyz[2], 3.25f);
  EXPECT_EQ(static_cast<uint8_t>(vertex[12]), 30);  // red
  EXPECT_EQ(static_cast<uint8_t>(vertex[13]), 20);
  EXPECT_EQ(static_cast<uint8_t>(vertex[14]), 10);
  std::memcpy(xyz, vertex + 15, sizeof(xyz));
  EXPECT_EQ(xyz[2], 10.f);
  EXPECT_EQ(static_cast<uint8_t>(vertex[15 + 12]), 3);

  EXPECT_EQ(WritePointCloudPly(path, points, cv::Mat(3, 3, CV_8UC3)).status().code(),
            absl::StatusCode::kInvalidArgument);
  EXPECT_EQ(WritePointCloudPly(path, cv::Mat(2, 3, CV_32FC1), colors).status().code(),
            absl::StatusCode::kInvalidArgument);
  EXPECT_EQ(WritePointCloudPly("/no/such/dir/c.ply", points, colors).status().code(),
            absl::StatusCode::kInternal);
}

TEST(WriteDepthPngMillimetresTest, WholeMillimetresAndZeroForInvalid) {
  const cv::Mat depth = (cv::Mat_<float>(1, 6) << 1.2344f, 0.0f, -1.0f, std::nanf(""), 65.535f, 70.f);
  const std::string path = Temp("depth_mm.png");
  ASSERT_TRUE(WriteDepthPngMillimetres(path, depth).ok());
  const cv::Mat stored = cv::imread(path, cv::IMREAD_UNCHANGED);
  ASSERT_EQ(stored.type(), CV_16UC1);
  EXPECT_EQ(stored.at<uint16_t>(0), 1234);
  EXPECT_EQ(stored.at<uint16_t>(1), 0);
  EXPECT_EQ(stored.at<uint16_t>(2), 0);
  EXPECT_EQ(stored.at<uint16_t>(3), 0);
  EXPECT_EQ(stored.at<uint16_t>(4), 65535);
  EXPECT_EQ(stored.at<uint16_t>(5), 0);  // Beyond 65.535 m: not clamped.
}

cv::Mat Texture(int w, int h) {
  cv::Mat image(h, w, CV_8UC3);
  cv::randu(image, 0, 255);
  return image;
}

TEST(LeftViewColorsTest, RectifiedOrUncalibratedPairsKeepTheImage) {
  const cv::Mat left = Texture(8, 6);
  EXPECT_EQ(cv::norm(*LeftViewColors(std::nullopt).InMapFrame(left, std::nullopt), left,
                     cv::NORM_INF), 0);
  v1::StereoCalibration rectified;
  rectified.set_rectified(true);
  EXPECT_EQ(cv::norm(*LeftViewColors(rectified).InMapFrame(left, std::nullopt), left,
                     cv::NORM_INF), 0);
}

TEST(LeftViewColorsTest, RawPairsAreRemappedLikeTheServerDoes) {
  const cv::Size size(64, 48);
  const cv::Mat k1 = (cv::Mat_<double>(3, 3) << 60, 0, 31, 0, 60, 23, 0, 0, 1);
  const cv::Mat d1 = (cv::Mat_<double>(1, 5) << -0.2, 0.05, 0.001, 0, 0);
  const cv::Mat r = cv::Mat::eye(3, 3, CV_64F);
  const cv::Mat t = (cv::Mat_<double>(3, 1) << -0.1, 0.002, 0);
  const v1::StereoCalibration calibration = *CalibrationFromOpenCv(k1, d1, k1, d1, r, t);
  // The rectification stereoRectify gives (what the server sends back).
  cv::Mat r1, r2, p1, p2, q;
  cv::stereoRectify(k1, d1, k1, d1, size, r, t, r1, r2, p1, p2, q, cv::CALIB_ZERO_DISPARITY, 0,
                    size);
  v1::Rectification rectification;
  for (int i = 0; i < 9; ++i) rectification.add_r1(r1.at<double>(i / 3, i % 3));
  for (int i = 0; i < 12; ++i) rectification.add_p1(p1.at<double>(i / 4, i % 4));
  rectification.set_width(size.width);
  rectification.set_height(size.height);

  const cv::Mat left = Texture(size.width, size.height);
  cv::Mat map_x, map_y, expected;
  cv::initUndistortRectifyMap(k1, d1, r1, p1, size, CV_32FC1, map_x, map_y);
  cv::remap(left, expected, map_x, map_y, cv::INTER_LINEAR);
  LeftViewColors colors(calibration);
  for (int call = 0; call < 2; ++call) {  // The second call reuses the tables.
    absl::StatusOr<cv::Mat> got = colors.InMapFrame(left, rectification);
    ASSERT_TRUE(got.ok()) << got.status();
    EXPECT_EQ(cv::norm(*got, expected, cv::NORM_INF), 0);
  }
  EXPECT_GT(cv::norm(expected, left, cv::NORM_INF), 0);

  EXPECT_EQ(colors.InMapFrame(left, std::nullopt).status().code(),
            absl::StatusCode::kInvalidArgument);
  rectification.set_width(10);
  EXPECT_EQ(colors.InMapFrame(left, rectification).status().code(),
            absl::StatusCode::kInvalidArgument);
}

TEST(LeftViewColorsTest, FisheyePairsAreRemappedWithTheFisheyeModel) {
  const cv::Size size(64, 48);
  const cv::Mat k1 = (cv::Mat_<double>(3, 3) << 30, 0, 31, 0, 30, 23, 0, 0, 1);
  const cv::Mat d1 = (cv::Mat_<double>(1, 4) << 0.04, -0.012, 0.003, -0.0008);
  const cv::Mat r = cv::Mat::eye(3, 3, CV_64F);
  const cv::Mat t = (cv::Mat_<double>(3, 1) << -0.1, 0.002, 0);
  OpenCvCameraModel model;
  model.distortion_model = v1::DISTORTION_MODEL_EQUIDISTANT;
  const v1::StereoCalibration calibration = *CalibrationFromOpenCv(k1, d1, k1, d1, r, t, model);
  cv::Mat r1, r2, p1, p2, q;
  cv::fisheye::stereoRectify(k1, d1, k1, d1, size, r, t, r1, r2, p1, p2, q,
                             cv::CALIB_ZERO_DISPARITY, size, 0);
  v1::Rectification rectification;
  for (int i = 0; i < 9; ++i) rectification.add_r1(r1.at<double>(i / 3, i % 3));
  for (int i = 0; i < 12; ++i) rectification.add_p1(p1.at<double>(i / 4, i % 4));
  rectification.set_width(size.width);
  rectification.set_height(size.height);
  const cv::Mat left = Texture(size.width, size.height);
  cv::Mat map_x, map_y, expected, pinhole_x, pinhole_y, pinhole;
  cv::fisheye::initUndistortRectifyMap(k1, d1, r1, p1, size, CV_32FC1, map_x, map_y);
  cv::remap(left, expected, map_x, map_y, cv::INTER_LINEAR);
  absl::StatusOr<cv::Mat> got = LeftViewColors(calibration).InMapFrame(left, rectification);
  ASSERT_TRUE(got.ok()) << got.status();
  EXPECT_EQ(cv::norm(*got, expected, cv::NORM_INF), 0);
  // Not what the pinhole model would have made of the same coefficients.
  cv::initUndistortRectifyMap(k1, d1, r1, p1, size, CV_32FC1, pinhole_x, pinhole_y);
  cv::remap(left, pinhole, pinhole_x, pinhole_y, cv::INTER_LINEAR);
  EXPECT_GT(cv::norm(*got, pinhole, cv::NORM_INF), 0);
}

TEST(DecodeImageBgrTest, EncodedAndRawImagesComeBackInImreadOrder) {
  const cv::Mat bgr = Texture(5, 4);
  const v1::Image raw = *wire::EncodeImage(bgr);  // RGB8 on the wire.
  EXPECT_EQ(cv::norm(*DecodeImageBgr(raw, "left"), bgr, cv::NORM_INF), 0);
  std::vector<uchar> png;
  cv::imencode(".png", bgr, png);
  v1::Image encoded;
  encoded.set_format(v1::PIXEL_FORMAT_ENCODED);
  encoded.set_data(std::string(png.begin(), png.end()));
  EXPECT_EQ(cv::norm(*DecodeImageBgr(encoded, "left"), bgr, cv::NORM_INF), 0);
  encoded.set_data("not an image");
  absl::StatusOr<cv::Mat> bad = DecodeImageBgr(encoded, "left.png");
  EXPECT_EQ(bad.status().code(), absl::StatusCode::kInvalidArgument);
  EXPECT_NE(bad.status().message().find("left.png"), std::string::npos);
}

}  // namespace
}  // namespace depth::client
