// depthctl eval, calibrate and --calib against a real depth_server (SGBM), as
// processes with files on disk. Cases named *NeedsServerCalibration need the
// server's calibrated path (issue 16: rectification, metric depth, points).
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <iterator>
#include <limits>
#include <map>
#include <regex>

#include <opencv2/calib3d.hpp>
#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>

#include "absl/strings/match.h"
#include "absl/strings/str_cat.h"
#include "absl/strings/str_format.h"
#include "client/calibration_files.h"
#include "client/depth_client.h"
#include "client/map_io.h"
#include "tests/support/aloe.h"
#include "tests/support/fixtures.h"
#include "tests/support/subprocess.h"
#include "tests/support/test_directory.h"

namespace depth {
namespace {

namespace fs = std::filesystem;
using testing::Subprocess;

const fs::path kOpenCvData = "/usr/share/doc/opencv-doc/examples/data";

class SgbmServerTest : public ::testing::Test {
 protected:
  void SetUp() override {
    dir_ = testing::FreshTestDirectory();
    server_ = std::make_unique<Subprocess>(std::vector<std::string>{
        testing::BuiltBinary("depth_server"), "--host=127.0.0.1", "--port=0",
        "--metrics_port=-1", "--stereo_engine=sgbm", "--lame_duck_ms=0"});
    const auto port = server_->WaitForLine("listening on port ([0-9]+)", std::chrono::seconds(120));
    ASSERT_TRUE(port.has_value()) << server_->output();
    address_ = "127.0.0.1:" + *port;
  }
  void TearDown() override { fs::remove_all(dir_); }

  int Depthctl(const std::vector<std::string>& args, std::string* output) {
    std::vector<std::string> argv = {testing::BuiltBinary("depthctl")};
    argv.insert(argv.end(), args.begin(), args.end());
    Subprocess ctl(argv);
    const int code = ctl.Wait();
    *output = ctl.output();
    return code;
  }

  std::string Path(const std::string& relative) const { return (dir_ / relative).string(); }

  // `depthctl calibrate` on OpenCV's 13 chessboard pairs into calib.yml, read
  // back. The test asserts on what it returns.
  absl::StatusOr<client::CalibrationFile> CalibrateChessboardPairs() {
    std::string output;
    const int code = Depthctl({"calibrate", "--left_glob=" + (kOpenCvData / "left*[0-9].jpg").string(),
                               "--right_glob=" + (kOpenCvData / "right*[0-9].jpg").string(),
                               "--board=9x6", "--square=0.025", "--out=" + Path("calib.yml")},
                              &output);
    if (code != 0) return absl::InternalError("depthctl calibrate failed: " + output);
    return client::ReadCalibrationFile(Path("calib.yml"));
  }

  fs::path dir_;
  std::unique_ptr<Subprocess> server_;
  std::string address_;
};

// key=value fields of the first line starting with `prefix`.
std::map<std::string, std::string> Fields(const std::string& output, const std::string& prefix) {
  std::map<std::string, std::string> fields;
  const size_t start = output.find(prefix);
  if (start == std::string::npos) return fields;
  const std::string line = output.substr(start, output.find('\n', start) - start);
  const std::regex field(R"((\w+)=([^ ]+))");
  for (auto it = std::sregex_iterator(line.begin(), line.end(), field); it != std::sregex_iterator(); ++it) {
    fields[(*it)[1]] = (*it)[2];
  }
  return fields;
}

double Number(const std::map<std::string, std::string>& fields, const std::string& key) {
  const auto it = fields.find(key);
  return it == fields.end() ? std::nan("") : std::stod(it->second);
}

// Aloe's ground truth (8-bit, 0 = unknown) at full size.
cv::Mat AloeGroundTruth(const testing::AloePair& aloe) {
  cv::Mat gt;
  aloe.ground_truth.convertTo(gt, CV_32FC1);
  return gt;
}

void WriteBgr(const cv::Mat& rgb, const std::string& path) {
  cv::Mat bgr;
  cv::cvtColor(rgb, bgr, cv::COLOR_RGB2BGR);
  ASSERT_TRUE(cv::imwrite(path, bgr));
}

// Middlebury 2006's Aloe rig at full size: f 3740 px, baseline 160 mm; this
// crop of it has no offset between the principal points.
constexpr char kAloeCalib[] =
    "cam0=[3740 0 641; 0 3740 555; 0 0 1]\ncam1=[3740 0 641; 0 3740 555; 0 0 1]\n"
    "doffs=0\nbaseline=160\nwidth=1282\nheight=1110\nndisp=256\n";

TEST_F(SgbmServerTest, EvalAloeAsMiddleburyAndAsKitti) {
  testing::AloePair aloe;
  if (!testing::LoadAloe(&aloe)) GTEST_SKIP() << "opencv-doc's Aloe pair is not installed";
  // Middlebury 2014 layout: unknown ground truth is inf in the PFM.
  fs::create_directories(dir_ / "middlebury" / "Aloe");
  WriteBgr(aloe.left_rgb, Path("middlebury/Aloe/im0.png"));
  WriteBgr(aloe.right_rgb, Path("middlebury/Aloe/im1.png"));
  cv::Mat gt_pfm = AloeGroundTruth(aloe);
  gt_pfm.setTo(std::numeric_limits<float>::infinity(), aloe.ground_truth == 0);
  ASSERT_TRUE(client::WritePfm(Path("middlebury/Aloe/disp0GT.pfm"), gt_pfm).ok());
  std::ofstream(Path("middlebury/Aloe/calib.txt")) << kAloeCalib;
  // KITTI 2015 layout: disparity x 256 in 16 bits, 0 = unknown.
  for (const char* sub : {"image_2", "image_3", "disp_occ_0"}) fs::create_directories(dir_ / "kitti" / sub);
  WriteBgr(aloe.left_rgb, Path("kitti/image_2/000000_10.png"));
  WriteBgr(aloe.right_rgb, Path("kitti/image_3/000000_10.png"));
  cv::Mat gt_kitti;
  AloeGroundTruth(aloe).convertTo(gt_kitti, CV_16UC1, 256.0);
  ASSERT_TRUE(cv::imwrite(Path("kitti/disp_occ_0/000000_10.png"), gt_kitti));

  std::string middlebury, kitti;
  ASSERT_EQ(Depthctl({"eval", "--server=" + address_, "--dataset=" + Path("middlebury"),
                      "--format=middlebury"}, &middlebury), 0) << middlebury;
  // KITTI has no ndisp: the same search range as calib.txt's by flag.
  ASSERT_EQ(Depthctl({"eval", "--server=" + address_, "--dataset=" + Path("kitti"),
                      "--format=kitti", "--max_disparity=256"}, &kitti), 0) << kitti;
  std::printf("middlebury:\n%skitti:\n%s", middlebury.c_str(), kitti.c_str());
  const auto mb = Fields(middlebury, "pair=Aloe");
  const auto kt = Fields(kitti, "pair=000000_10");
  EXPECT_EQ(mb.at("size"), "1282x1110");
  const int64_t known = cv::countNonZero(aloe.ground_truth);
  EXPECT_EQ(Number(mb, "gt_pixels"), known);
  // The same pixels, images and ground truth: the same figures either way.
  for (const char* key : {"gt_pixels", "density", "bad1", "bad2", "bad3", "epe", "d1"}) {
    EXPECT_EQ(mb.at(key), kt.at(key)) << key;
  }
  // SGBM on Aloe: most pixels within 3 px (holes count as errors).
  EXPECT_LT(Number(mb, "bad3"), 25.0) << middlebury;
  EXPECT_LE(Number(mb, "bad3"), Number(mb, "bad2"));
  EXPECT_LE(Number(mb, "bad2"), Number(mb, "bad1"));
  EXPECT_LE(Number(mb, "d1"), Number(mb, "bad3"));
  EXPECT_GT(Number(mb, "density"), 80.0);
  const auto overall = Fields(middlebury, "pairs=1 ");
  EXPECT_EQ(overall.at("bad2"), mb.at("bad2"));
}

TEST_F(SgbmServerTest, RectifiedAloeCalibGivesMetricDepthAndPointsNeedsServerCalibration) {
  testing::AloePair aloe;
  if (!testing::LoadAloe(&aloe)) GTEST_SKIP() << "opencv-doc's Aloe pair is not installed";
  // doffs 10 (the right principal point 10 px further right).
  std::ofstream(Path("calib.txt"))
      << "cam0=[3740 0 641; 0 3740 555; 0 0 1]\ncam1=[3740 0 651; 0 3740 555; 0 0 1]\n"
         "doffs=10\nbaseline=160\nwidth=1282\nheight=1110\n";
  WriteBgr(aloe.left_rgb, Path("left.png"));
  WriteBgr(aloe.right_rgb, Path("right.png"));
  std::string output;
  ASSERT_EQ(Depthctl({"stereo", "--server=" + address_, "--left=" + Path("left.png"),
                      "--right=" + Path("right.png"), "--calib=" + Path("calib.txt"),
                      "--outputs=disparity,depth,point_cloud", "--out_dir=" + Path("out")},
                     &output), 0) << output;
  absl::StatusOr<cv::Mat> disparity = client::ReadPfm(Path("out/disparity.pfm"));
  absl::StatusOr<cv::Mat> depth = client::ReadPfm(Path("out/depth.pfm"));
  ASSERT_TRUE(disparity.ok() && depth.ok()) << output;
  const cv::Mat mm = cv::imread(Path("out/depth_mm.png"), cv::IMREAD_UNCHANGED);
  ASSERT_EQ(mm.type(), CV_16UC1);
  int64_t valid = 0;
  for (int y = 0; y < disparity->rows; ++y) {
    for (int x = 0; x < disparity->cols; ++x) {
      const float d = disparity->at<float>(y, x), z = depth->at<float>(y, x);
      if (!(d > 0)) {
        EXPECT_FALSE(std::isfinite(z) && z > 0) << x << "," << y;
        continue;
      }
      ++valid;
      // Z = f B / (d + doffs), in metres like the converted baseline.
      const double expected = 3740.0 * 0.160 / (d + 10.0);
      if (std::abs(z - expected) > 1e-4 * expected) ADD_FAILURE() << x << "," << y << ": " << z;
      if (expected <= 65.535) EXPECT_NEAR(mm.at<uint16_t>(y, x), expected * 1000, 1.0) << x << "," << y;
      if (HasFailure()) return;
    }
  }
  EXPECT_GT(valid, disparity->total() / 2);
  EXPECT_TRUE(absl::StrContains(output, absl::StrCat("points=", valid))) << output;
}

// Calibrate from OpenCV's chessboard pairs, send a raw pair with that
// calibration, and measure the board in the returned point cloud.
TEST_F(SgbmServerTest, RawChessboardPairWithItsCalibrationNeedsServerCalibration) {
  if (!fs::exists(kOpenCvData / "left01.jpg")) GTEST_SKIP() << "opencv-doc's chessboard pairs are not installed";
  std::string output;
  absl::StatusOr<client::CalibrationFile> calib = CalibrateChessboardPairs();
  ASSERT_TRUE(calib.ok()) << calib.status();

  const std::string left = (kOpenCvData / "left01.jpg").string();
  const std::string right = (kOpenCvData / "right01.jpg").string();
  ASSERT_EQ(Depthctl({"stereo", "--server=" + address_, "--left=" + left, "--right=" + right,
                      "--calib=" + Path("calib.yml"), "--max_disparity=256",
                      "--out_dir=" + Path("out")}, &output), 0) << output;
  EXPECT_TRUE(fs::exists(Path("out/points.ply")));
  EXPECT_TRUE(fs::exists(Path("out/depth_mm.png")));  // depthctl calibrate's unit is metres.

  // The same call through the library, for the rectification and the cloud.
  client::ClientOptions options;
  options.target = address_;
  std::unique_ptr<client::DepthClient> depth = *client::DepthClient::Create(options);
  client::StereoCallOptions call;
  call.calibration = calib->calibration;
  client::SetOutputs({v1::OUTPUT_DISPARITY, v1::OUTPUT_POINT_CLOUD}, &call.stereo);
  call.stereo.set_max_disparity(256);
  absl::StatusOr<client::StereoResult> result =
      depth->EstimateStereo(*client::StereoFrameFromFiles(left, right), call);
  ASSERT_TRUE(result.ok()) << result.status();
  ASSERT_TRUE(result->rectification.has_value());
  ASSERT_EQ(result->point_cloud.type(), CV_32FC3);
  const v1::Rectification& r = *result->rectification;
  ASSERT_EQ(r.r1_size(), 9);
  ASSERT_EQ(r.p1_size(), 12);

  // The board's corners in the raw image, mapped into the rectified frame.
  std::vector<cv::Point2f> raw_corners;
  const cv::Mat gray = cv::imread(left, cv::IMREAD_GRAYSCALE);
  ASSERT_TRUE(cv::findChessboardCorners(gray, cv::Size(9, 6), raw_corners));
  cv::cornerSubPix(gray, raw_corners, cv::Size(11, 11), cv::Size(-1, -1),
                   cv::TermCriteria(cv::TermCriteria::COUNT + cv::TermCriteria::EPS, 30, 0.01));
  const client::CalibrationMatrices m = client::ToOpenCv(calib->calibration);
  const cv::Mat r1 = cv::Mat(std::vector<double>(r.r1().begin(), r.r1().end()), true).reshape(1, 3);
  const cv::Mat p1 = cv::Mat(std::vector<double>(r.p1().begin(), r.p1().end()), true).reshape(1, 3);
  std::vector<cv::Point2f> corners;
  cv::undistortPoints(raw_corners, corners, m.k1, m.d1, r1, p1);
  std::vector<cv::Vec3f> points;
  for (const cv::Point2f& c : corners) {
    const int x = static_cast<int>(std::lround(c.x)), y = static_cast<int>(std::lround(c.y));
    points.push_back(x >= 0 && y >= 0 && x < result->point_cloud.cols && y < result->point_cloud.rows
                         ? result->point_cloud.at<cv::Vec3f>(y, x)
                         : cv::Vec3f(NAN, NAN, NAN));
  }
  // Neighbouring corners are one square (25 mm) apart.
  std::vector<double> errors;
  for (int row = 0; row < 6; ++row) {
    for (int col = 0; col < 9; ++col) {
      const cv::Vec3f& p = points[row * 9 + col];
      for (const int next : {col + 1 < 9 ? row * 9 + col + 1 : -1, row + 1 < 6 ? (row + 1) * 9 + col : -1}) {
        if (next < 0) continue;
        const cv::Vec3f& q = points[next];
        if (!std::isfinite(p[2]) || !std::isfinite(q[2])) continue;
        errors.push_back(std::abs(cv::norm(p - q) - 0.025) / 0.025);
      }
    }
  }
  ASSERT_GT(errors.size(), 40u) << "too few corners with a valid point";
  std::sort(errors.begin(), errors.end());
  const double median = errors[errors.size() / 2];
  std::printf("corner spacing: %zu neighbour pairs, median relative error %.2f%%\n", errors.size(),
              100 * median);
  EXPECT_LT(median, 0.10);
}

// A ROS camera_info YAML of one camera, as camera_calibration writes it.
void WriteRosCameraInfo(const std::string& path, const std::string& name, const cv::Mat& k,
                        const cv::Mat& d, const cv::Mat& r, const cv::Mat& p, cv::Size size) {
  const auto matrix = [](const char* key, const cv::Mat& m) {
    std::string data;
    for (int i = 0; i < static_cast<int>(m.total()); ++i) {
      absl::StrAppendFormat(&data, "%s%.17g", i ? ", " : "", m.at<double>(i));
    }
    return absl::StrFormat("%s:\n  rows: %d\n  cols: %d\n  data: [%s]\n", key, m.rows, m.cols,
                           data);
  };
  std::ofstream(path) << "image_width: " << size.width << "\nimage_height: " << size.height
                      << "\ncamera_name: " << name << "\n"
                      << matrix("camera_matrix", k) << "distortion_model: plumb_bob\n"
                      << matrix("distortion_coefficients", d.reshape(1, 1))
                      << matrix("rectification_matrix", r) << matrix("projection_matrix", p);
}

// The chessboard sample's own calibration as a ROS camera_info pair gives the
// depth its OpenCV YAML gives; a pair of another size is refused.
TEST_F(SgbmServerTest, RosCameraInfoPairGivesTheDepthOfTheOpenCvYamlNeedsServerCalibration) {
  if (!fs::exists(kOpenCvData / "left01.jpg")) GTEST_SKIP() << "opencv-doc's chessboard pairs are not installed";
  std::string output;
  absl::StatusOr<client::CalibrationFile> calib = CalibrateChessboardPairs();
  ASSERT_TRUE(calib.ok()) << calib.status();
  const client::CalibrationMatrices m = client::ToOpenCv(calib->calibration);
  const cv::Size size(640, 480);
  cv::Mat r1, r2, p1, p2, q;
  cv::stereoRectify(m.k1, m.d1, m.k2, m.d2, size, m.r, m.t, r1, r2, p1, p2, q,
                    cv::CALIB_ZERO_DISPARITY, 0, size);
  WriteRosCameraInfo(Path("left.yaml"), "left", m.k1, m.d1, r1, p1, size);
  WriteRosCameraInfo(Path("right.yaml"), "right", m.k2, m.d2, r2, p2, size);

  const std::string left = (kOpenCvData / "left01.jpg").string();
  const std::string right = (kOpenCvData / "right01.jpg").string();
  for (const auto& [calib_flag, out] :
       {std::pair{Path("calib.yml"), Path("yaml")},
        std::pair{Path("left.yaml") + "," + Path("right.yaml"), Path("ros")}}) {
    ASSERT_EQ(Depthctl({"stereo", "--server=" + address_, "--left=" + left, "--right=" + right,
                        "--calib=" + calib_flag, "--max_disparity=256", "--outputs=disparity,depth",
                        "--out_dir=" + out}, &output), 0) << output;
  }
  absl::StatusOr<cv::Mat> yaml = client::ReadPfm(Path("yaml/depth.pfm"));
  absl::StatusOr<cv::Mat> ros = client::ReadPfm(Path("ros/depth.pfm"));
  ASSERT_TRUE(yaml.ok() && ros.ok()) << yaml.status() << ros.status();
  ASSERT_EQ(yaml->size(), ros->size());
  std::vector<double> differences;
  for (int i = 0; i < static_cast<int>(yaml->total()); ++i) {
    const float a = yaml->at<float>(i), b = ros->at<float>(i);
    if (std::isfinite(a) && std::isfinite(b) && a > 0) differences.push_back(std::abs(b - a) / a);
  }
  ASSERT_GT(differences.size(), yaml->total() / 4);
  std::nth_element(differences.begin(), differences.begin() + differences.size() / 2,
                   differences.end());
  const double median = differences[differences.size() / 2];
  std::printf("ROS vs OpenCV YAML depth: %zu pixels, median relative difference %.3g\n",
              differences.size(), median);
  RecordProperty("ros_vs_yaml_median_relative_depth_difference", absl::StrCat(median));
  EXPECT_LT(median, 1e-3);

  // Half-size images with the 640x480 calibration: refused naming both sizes.
  cv::Mat half_left, half_right;
  cv::resize(cv::imread(left), half_left, cv::Size(), 0.5, 0.5, cv::INTER_AREA);
  cv::resize(cv::imread(right), half_right, cv::Size(), 0.5, 0.5, cv::INTER_AREA);
  cv::imwrite(Path("half_left.png"), half_left);
  cv::imwrite(Path("half_right.png"), half_right);
  EXPECT_NE(Depthctl({"stereo", "--server=" + address_, "--left=" + Path("half_left.png"),
                      "--right=" + Path("half_right.png"), "--calib=" + Path("calib.yml"),
                      "--out_dir=" + Path("half")}, &output), 0);
  EXPECT_TRUE(absl::StrContains(output, "calibration.image_width: the calibration was made at "
                                        "640x480 but the images are 320x240"))
      << output;
}

}  // namespace
}  // namespace depth
