#include "client/calibration_files.h"

#include <filesystem>
#include <fstream>

#include <gtest/gtest.h>
#include <opencv2/core.hpp>

#include "absl/strings/str_split.h"

#include "tests/support/build_paths.h"
#include "tests/support/test_directory.h"

namespace depth::client {
namespace {

namespace fs = std::filesystem;

class CalibrationFilesTest : public ::testing::Test {
 protected:
  void SetUp() override {
    dir_ = depth::testing::FreshTestDirectory();
  }

  std::string Write(const std::string& name, const std::string& text) {
    const std::string path = (dir_ / name).string();
    std::ofstream(path) << text;
    return path;
  }

  // K1 D1 K2 D2 R T through cv::FileStorage, K named `k_name` (K or M).
  std::string WriteOpenCv(const std::string& name, const std::string& k_name) {
    const std::string path = (dir_ / name).string();
    cv::FileStorage fs(path, cv::FileStorage::WRITE);
    const cv::Mat k1 = (cv::Mat_<double>(3, 3) << 500, 0, 320, 0, 501, 240, 0, 0, 1);
    const cv::Mat k2 = (cv::Mat_<double>(3, 3) << 510, 0, 330, 0, 511, 250, 0, 0, 1);
    // Row or column vectors, double or float: as different writers store them.
    fs << k_name + "1" << k1 << "D1" << (cv::Mat_<double>(1, 5) << 0.1, -0.2, 0.001, 0.002, 0.05);
    fs << k_name + "2" << k2 << "D2" << (cv::Mat_<float>(5, 1) << -0.1f, 0.2f, 0.f, 0.f, 0.f);
    fs << "R" << cv::Mat::eye(3, 3, CV_64F) << "T" << (cv::Mat_<double>(3, 1) << -0.12, 0.001, 0);
    return path;
  }

  fs::path dir_;
};

void ExpectRawOpenCvPair(const v1::StereoCalibration& c) {
  EXPECT_FALSE(c.rectified());
  EXPECT_EQ(c.left().fx(), 500);
  EXPECT_EQ(c.left().fy(), 501);
  EXPECT_EQ(c.left().cx(), 320);
  EXPECT_EQ(c.left().cy(), 240);
  ASSERT_EQ(c.left().distortion_size(), 5);
  EXPECT_EQ(c.left().distortion(4), 0.05);
  EXPECT_EQ(c.right().cx(), 330);
  ASSERT_EQ(c.right().distortion_size(), 5);
  EXPECT_EQ(c.left().distortion_model(), v1::DISTORTION_MODEL_UNSPECIFIED);
  EXPECT_FLOAT_EQ(c.right().distortion(1), 0.2f);
  ASSERT_EQ(c.rotation_size(), 9);
  EXPECT_EQ(c.rotation(4), 1);
  ASSERT_EQ(c.translation_size(), 3);
  EXPECT_EQ(c.translation(0), -0.12);
}

TEST_F(CalibrationFilesTest, OpenCvYamlAndXmlWithKOrMNames) {
  for (const std::string& name : {"k.yml", "m.yml", "k.xml", "m.xml"}) {
    absl::StatusOr<CalibrationFile> file = ReadCalibrationFile(
        WriteOpenCv(name, name[0] == 'k' ? "K" : "M"));
    ASSERT_TRUE(file.ok()) << name << ": " << file.status();
    ExpectRawOpenCvPair(file->calibration);
    // Nothing in these files says the unit.
    EXPECT_EQ(file->length_unit, "") << name;
  }
}

TEST_F(CalibrationFilesTest, WrittenYamlReadsBack) {
  CalibrationFile written;
  written.calibration = ReadCalibrationFile(WriteOpenCv("in.yml", "K"))->calibration;
  written.length_unit = kMetres;
  written.calibration.set_image_width(640);
  written.calibration.set_image_height(480);
  written.rms_reprojection_error_px = 0.25;
  const std::string path = (dir_ / "out.yml").string();
  ASSERT_TRUE(WriteCalibrationYaml(path, written).ok());
  absl::StatusOr<CalibrationFile> read = ReadCalibrationFile(path);
  ASSERT_TRUE(read.ok()) << read.status();
  ExpectRawOpenCvPair(read->calibration);
  EXPECT_EQ(read->length_unit, kMetres);
  EXPECT_EQ(read->calibration.image_width(), 640u);
  EXPECT_EQ(read->calibration.image_height(), 480u);
  EXPECT_EQ(read->rms_reprojection_error_px, 0.25);
}

TEST_F(CalibrationFilesTest, MiddleburyIsRectifiedWithTheBaselineInMetres) {
  // Middlebury 2014's Adirondack calib.txt.
  absl::StatusOr<CalibrationFile> file = ReadCalibrationFile(Write("calib.txt",
      "cam0=[4161.221 0 1445.577; 0 4161.221 984.686; 0 0 1]\n"
      "cam1=[4161.221 0 1654.636; 0 4161.221 984.686; 0 0 1]\n"
      "doffs=209.059\nbaseline=176.252\nwidth=2880\nheight=1988\nndisp=280\nisint=0\n"
      "vmin=33\nvmax=218\ndyavg=0\ndymax=0\n"));
  ASSERT_TRUE(file.ok()) << file.status();
  const v1::StereoCalibration& c = file->calibration;
  EXPECT_TRUE(c.rectified());
  EXPECT_EQ(c.left().fx(), 4161.221);
  EXPECT_EQ(c.left().cx(), 1445.577);
  EXPECT_EQ(c.right().cx(), 1654.636);
  EXPECT_EQ(c.right().cy(), 984.686);
  EXPECT_EQ(c.left().distortion_size(), 0);
  EXPECT_DOUBLE_EQ(c.translation(0), -0.176252);
  EXPECT_EQ(c.translation(1), 0);
  EXPECT_EQ(c.rotation(0), 1);
  EXPECT_EQ(file->length_unit, kMetres);
  EXPECT_EQ(c.image_width(), 2880u);
  EXPECT_EQ(c.image_height(), 1988u);
  EXPECT_EQ(file->disparity_levels, 280);
}

TEST_F(CalibrationFilesTest, KittiIsRectifiedWithTheBaselineFromTheProjections) {
  absl::StatusOr<CalibrationFile> file = ReadCalibrationFile(Write("calib_cam_to_cam.txt",
      "calib_time: 09-Jan-2012 13:57:47\ncorner_dist: 9.950000e-02\n"
      "S_rect_02: 1.242000e+03 3.750000e+02\n"
      "P_rect_02: 7.215377e+02 0.000000e+00 6.095593e+02 4.485728e+01 0.000000e+00 "
      "7.215377e+02 1.728540e+02 2.163791e-01 0.000000e+00 0.000000e+00 1.000000e+00 "
      "2.745884e-03\n"
      "P_rect_03: 7.215377e+02 0.000000e+00 6.095593e+02 -3.395242e+02 0.000000e+00 "
      "7.215377e+02 1.728540e+02 2.199936e+00 0.000000e+00 0.000000e+00 1.000000e+00 "
      "2.729905e-03\n"));
  ASSERT_TRUE(file.ok()) << file.status();
  const v1::StereoCalibration& c = file->calibration;
  EXPECT_TRUE(c.rectified());
  EXPECT_EQ(c.left().fx(), 721.5377);
  EXPECT_EQ(c.left().cy(), 172.854);
  EXPECT_EQ(c.right().cx(), 609.5593);
  EXPECT_NEAR(c.translation(0), -(44.85728 + 339.5242) / 721.5377, 1e-12);
  EXPECT_NEAR(-c.translation(0), 0.5327, 1e-4);
  EXPECT_EQ(file->length_unit, kMetres);
  EXPECT_EQ(c.image_width(), 1242u);
  EXPECT_EQ(c.image_height(), 375u);
}

TEST_F(CalibrationFilesTest, OpenCvSampleStereoCalibFileIsAnImageListNotACalibration) {
  // opencv-doc's stereo_calib.xml lists the chessboard images; it must be
  // refused by name, not read as an empty calibration.
  const std::string sample = "/usr/share/doc/opencv-doc/examples/data/stereo_calib.xml";
  if (!fs::exists(sample)) GTEST_SKIP() << "opencv-doc is not installed";
  absl::StatusOr<CalibrationFile> file = ReadCalibrationFile(sample);
  EXPECT_EQ(file.status().code(), absl::StatusCode::kInvalidArgument);
  EXPECT_NE(file.status().message().find(sample), std::string::npos) << file.status();
  EXPECT_NE(file.status().message().find("K1 or M1"), std::string::npos) << file.status();
}

// Each bad file's error names the file and the entry.
TEST_F(CalibrationFilesTest, ErrorsNameTheFileAndTheEntry) {
  const std::string good_cam = "[700 0 300; 0 700 200; 0 0 1]";
  const struct {
    const char* name;
    std::string text;
    const char* entry;
  } cases[] = {
      {"bad_number.txt", "cam0=" + good_cam + "\ncam1=" + good_cam + "\nbaseline=abc\n", "baseline"},
      {"k_shape.yml",
       "%YAML:1.0\nK1: !!opencv-matrix\n   rows: 2\n   cols: 2\n   dt: d\n   data: [ 1., 0., 0., 1. ]\n"
       "D1: !!opencv-matrix\n   rows: 1\n   cols: 4\n   dt: d\n   data: [ 0., 0., 0., 0. ]\n",
       "K1: expected 9 values"},
      {"no_t.yml",
       "%YAML:1.0\nK1: !!opencv-matrix\n   rows: 3\n   cols: 3\n   dt: d\n   data: [ 5., 0., 1., 0., 5., 1., 0., 0., 1. ]\n"
       "D1: !!opencv-matrix\n   rows: 1\n   cols: 3\n   dt: d\n   data: [ 0., 0., 0. ]\n",
       "D1: expected 0, 4, 5 or 8"},
      {"unknown.txt", "hello\n", "neither OpenCV"},
  };
  for (const auto& c : cases) {
    const std::string path = Write(c.name, c.text);
    absl::StatusOr<CalibrationFile> file = ReadCalibrationFile(path);
    ASSERT_FALSE(file.ok()) << c.name;
    EXPECT_EQ(file.status().code(), absl::StatusCode::kInvalidArgument) << c.name;
    EXPECT_NE(file.status().message().find(path), std::string::npos) << file.status();
    EXPECT_NE(file.status().message().find(c.entry), std::string::npos) << c.name << ": " << file.status();
  }
  absl::StatusOr<CalibrationFile> missing = ReadCalibrationFile((dir_ / "none.yml").string());
  EXPECT_EQ(missing.status().code(), absl::StatusCode::kNotFound);
  EXPECT_NE(missing.status().message().find("none.yml"), std::string::npos);
}

// The refusals both clients' readers share (tests/python reads the same list).
TEST(SharedCalibrationFilesTest, EveryReaderRefusesTheBadFilesNamingTheEntry) {
  const std::string dir = std::string(depth::testing::SourceDir()) + "/tests/client/testdata/calibration/";
  std::ifstream list(dir + "refusals.txt");
  ASSERT_TRUE(list.good());
  int cases = 0;
  for (std::string line; std::getline(list, line);) {
    if (line.empty() || line[0] == '#') continue;
    const size_t tab = line.find('\t');
    ASSERT_NE(tab, std::string::npos) << line;
    const std::string path = dir + line.substr(0, tab), entry = line.substr(tab + 1);
    absl::StatusOr<CalibrationFile> file = ReadCalibrationFile(path);
    EXPECT_EQ(file.status().code(), absl::StatusCode::kInvalidArgument) << path << ": " << file.status();
    EXPECT_NE(file.status().message().find(path), std::string::npos) << file.status();
    EXPECT_NE(file.status().message().find(entry), std::string::npos) << file.status();
    ++cases;
  }
  EXPECT_GE(cases, 17);
}

TEST(SharedCalibrationFilesTest, DistortionModelAndImageSizeAreRead) {
  const std::string dir = std::string(depth::testing::SourceDir()) + "/tests/client/testdata/calibration/";
  absl::StatusOr<CalibrationFile> fisheye = ReadCalibrationFile(dir + "opencv_fisheye.yml");
  ASSERT_TRUE(fisheye.ok()) << fisheye.status();
  const v1::StereoCalibration& c = fisheye->calibration;
  EXPECT_EQ(c.left().distortion_model(), v1::DISTORTION_MODEL_EQUIDISTANT);
  EXPECT_EQ(c.right().distortion_model(), v1::DISTORTION_MODEL_EQUIDISTANT);
  ASSERT_EQ(c.left().distortion_size(), 4);
  EXPECT_EQ(c.left().distortion(3), -0.0008);
  EXPECT_EQ(c.image_width(), 320u);
  EXPECT_EQ(c.image_height(), 240u);
  EXPECT_EQ(fisheye->length_unit, kMetres);
  absl::StatusOr<CalibrationFile> sized = ReadCalibrationFile(dir + "opencv_image_size.yml");
  ASSERT_TRUE(sized.ok()) << sized.status();
  EXPECT_EQ(sized->calibration.image_width(), 320u);
  EXPECT_EQ(sized->calibration.image_height(), 240u);
  EXPECT_EQ(sized->calibration.left().distortion_model(), v1::DISTORTION_MODEL_UNSPECIFIED);

  // Written back with its model and size.
  const std::string path = ::testing::TempDir() + "/fisheye_out.yml";
  ASSERT_TRUE(WriteCalibrationYaml(path, *fisheye).ok());
  absl::StatusOr<CalibrationFile> again = ReadCalibrationFile(path);
  ASSERT_TRUE(again.ok()) << again.status();
  EXPECT_EQ(again->calibration.SerializeAsString(), c.SerializeAsString());
}

std::string Shared(const std::string& name) {
  return std::string(depth::testing::SourceDir()) + "/tests/client/testdata/calibration/" + name;
}

void ExpectSameCameras(const v1::StereoCalibration& got, const v1::StereoCalibration& want,
                       double tolerance) {
  const CalibrationMatrices g = ToOpenCv(got), w = ToOpenCv(want);
  for (auto [a, b] : {std::pair{g.k1, w.k1}, std::pair{g.d1, w.d1}, std::pair{g.k2, w.k2},
                      std::pair{g.d2, w.d2}, std::pair{g.r, w.r}, std::pair{g.t, w.t}}) {
    ASSERT_EQ(a.total(), b.total());
    EXPECT_LE(cv::norm(a, b, cv::NORM_INF), tolerance) << a << " vs " << b;
  }
}

TEST(SharedCalibrationFilesTest, RosCameraInfoPairGivesTheStereoExtrinsics) {
  absl::StatusOr<CalibrationFile> ros =
      ReadCalibrationFlag(Shared("ros_left.yaml") + "," + Shared("ros_right.yaml"));
  ASSERT_TRUE(ros.ok()) << ros.status();
  absl::StatusOr<CalibrationFile> expected = ReadCalibrationFile(Shared("ros_pair_expected.yml"));
  ASSERT_TRUE(expected.ok()) << expected.status();
  ExpectSameCameras(ros->calibration, expected->calibration, 1e-12);
  EXPECT_FALSE(ros->calibration.rectified());
  EXPECT_EQ(ros->calibration.left().distortion_model(), v1::DISTORTION_MODEL_PLUMB_BOB);
  EXPECT_EQ(ros->calibration.image_width(), 640u);
  EXPECT_EQ(ros->calibration.image_height(), 480u);
  EXPECT_EQ(ros->length_unit, kMetres);

  absl::StatusOr<CalibrationFile> rectified = ReadCalibrationFiles(
      Shared("ros_rectified_left.yaml"), Shared("ros_rectified_right.yaml"));
  ASSERT_TRUE(rectified.ok()) << rectified.status();
  EXPECT_TRUE(rectified->calibration.rectified());
  EXPECT_EQ(rectified->calibration.left().distortion_size(), 0);
  EXPECT_NEAR(rectified->calibration.translation(0), -0.12, 1e-12);
}

TEST(SharedCalibrationFilesTest, OpenCvSampleTwoFilesAreMerged) {
  absl::StatusOr<CalibrationFile> two = ReadCalibrationFiles(Shared("opencv_intrinsics.yml"),
                                                            Shared("opencv_extrinsics.yml"));
  ASSERT_TRUE(two.ok()) << two.status();
  absl::StatusOr<CalibrationFile> expected = ReadCalibrationFile(Shared("ros_pair_expected.yml"));
  ASSERT_TRUE(expected.ok());
  ExpectSameCameras(two->calibration, expected->calibration, 0);
  EXPECT_EQ(two->length_unit, "");
}

TEST(SharedCalibrationFilesTest, EveryReaderRefusesTheBadPairsNamingTheEntry) {
  std::ifstream list(Shared("pair_refusals.txt"));
  ASSERT_TRUE(list.good());
  int cases = 0;
  for (std::string line; std::getline(list, line);) {
    if (line.empty() || line[0] == '#') continue;
    const std::vector<std::string> parts = absl::StrSplit(line, '\t');
    ASSERT_EQ(parts.size(), 3u) << line;
    absl::StatusOr<CalibrationFile> file = ReadCalibrationFiles(Shared(parts[0]), Shared(parts[1]));
    EXPECT_EQ(file.status().code(), absl::StatusCode::kInvalidArgument) << line << ": " << file.status();
    EXPECT_NE(file.status().message().find(parts[2]), std::string::npos) << file.status();
    ++cases;
  }
  EXPECT_GE(cases, 8);
  EXPECT_EQ(ReadCalibrationFlag("a,b,c").status().code(), absl::StatusCode::kInvalidArgument);
}

TEST(CalibrationFilesKittiTest, RawCamerasAreBuiltBesideTheRectifiedOnes) {
  // KITTI raw 2011_09_26's calib_cam_to_cam.txt, cameras 02 and 03.
  const std::string path = ::testing::TempDir() + "/calib_cam_to_cam.txt";
  std::ofstream(path)
      << "S_02: 1.392000e+03 5.120000e+02\n"
         "K_02: 9.597910e+02 0.000000e+00 6.960217e+02 0.000000e+00 9.569251e+02 2.241806e+02 0.000000e+00 0.000000e+00 1.000000e+00\n"
         "D_02: -3.691481e-01 1.968681e-01 1.353473e-03 5.677587e-04 -6.770705e-02\n"
         "R_02: 9.999758e-01 -5.267463e-03 -4.552439e-03 5.251945e-03 9.999804e-01 -3.413835e-03 4.570332e-03 3.389843e-03 9.999838e-01\n"
         "T_02: 5.956621e-02 2.900141e-04 2.577209e-03\n"
         "S_rect_02: 1.242000e+03 3.750000e+02\n"
         "P_rect_02: 7.215377e+02 0.000000e+00 6.095593e+02 4.485728e+01 0.000000e+00 7.215377e+02 1.728540e+02 2.163791e-01 0.000000e+00 0.000000e+00 1.000000e+00 2.745884e-03\n"
         "S_03: 1.392000e+03 5.120000e+02\n"
         "K_03: 9.037596e+02 0.000000e+00 6.957519e+02 0.000000e+00 9.019653e+02 2.242509e+02 0.000000e+00 0.000000e+00 1.000000e+00\n"
         "D_03: -3.639558e-01 1.788651e-01 6.029694e-04 -3.922424e-04 -5.382460e-02\n"
         "R_03: 9.995599e-01 1.699522e-02 -2.431313e-02 -1.704422e-02 9.998531e-01 -1.809756e-03 2.427880e-02 2.223358e-03 9.997028e-01\n"
         "T_03: -4.731050e-01 5.551470e-03 -5.250882e-03\n"
         "P_rect_03: 7.215377e+02 0.000000e+00 6.095593e+02 -3.395242e+02 0.000000e+00 7.215377e+02 1.728540e+02 2.199936e+00 0.000000e+00 0.000000e+00 1.000000e+00 2.729905e-03\n";
  absl::StatusOr<CalibrationFile> file = ReadCalibrationFile(path);
  ASSERT_TRUE(file.ok()) << file.status();
  ASSERT_TRUE(file->unrectified.has_value());
  const v1::StereoCalibration& raw = *file->unrectified;
  EXPECT_FALSE(raw.rectified());
  EXPECT_EQ(raw.image_width(), 1392u);
  EXPECT_EQ(raw.image_height(), 512u);
  EXPECT_EQ(raw.left().fx(), 959.791);
  EXPECT_EQ(raw.right().distortion_size(), 5);
  // T = T_03 - R_03 R_02^T T_02: about 0.53 m to the left of camera 03's view.
  EXPECT_NEAR(raw.translation(0), -0.532, 0.002);
  EXPECT_EQ(&CalibrationForImages(*file, cv::Size(1392, 512)), &*file->unrectified);
  EXPECT_EQ(&CalibrationForImages(*file, cv::Size(1242, 375)), &file->calibration);
  EXPECT_EQ(&CalibrationForImages(*file, cv::Size(621, 188)), &file->calibration);

  std::ofstream(path) << "P_rect_02: 700 0 300 0 0 700 200 0 0 0 1 0\n"
                         "P_rect_03: 700 0 300 -300 0 700 200 0 0 0 1 0\nK_02: 1 0 0 0 1 0 0 0 1\n";
  absl::StatusOr<CalibrationFile> half = ReadCalibrationFile(path);
  EXPECT_NE(half.status().message().find("no D_02 entry"), std::string::npos) << half.status();
}

TEST(CalibrationFromOpenCvTest, TakesAnyMemoryLayout) {
  // stereoRectify's P1: its left 3x3 block is the rectified K, not continuous.
  const cv::Mat p1 = (cv::Mat_<double>(3, 4) << 500, 0, 320, 0, 0, 500, 240, 0, 0, 0, 1, 0);
  const cv::Mat t4 = (cv::Mat_<double>(2, 4) << 9, -0.1, 0, 0, 9, 9, 9, 9);
  const cv::Mat t = t4.row(0).colRange(1, 4);
  ASSERT_FALSE(p1.colRange(0, 3).isContinuous());
  absl::StatusOr<v1::StereoCalibration> c = CalibrationFromOpenCv(
      p1.colRange(0, 3), cv::Mat(), p1.colRange(0, 3), cv::Mat(), cv::Mat::eye(3, 3, CV_64F), t);
  ASSERT_TRUE(c.ok()) << c.status();
  EXPECT_EQ(c->left().cx(), 320);
  EXPECT_EQ(c->left().cy(), 240);
  EXPECT_EQ(c->translation(0), -0.1);
}

TEST(CalibrationFromOpenCvTest, RefusesNonFiniteValuesAndWrongCounts) {
  const cv::Mat k = (cv::Mat_<double>(3, 3) << 500, 0, 320, 0, 500, 240, 0, 0, 1);
  const cv::Mat r = cv::Mat::eye(3, 3, CV_64F);
  const cv::Mat t = (cv::Mat_<double>(3, 1) << -0.1, 0, 0);
  EXPECT_TRUE(CalibrationFromOpenCv(k, cv::Mat(), k, cv::Mat(), r, t).ok());
  cv::Mat bad_t = t.clone();
  bad_t.at<double>(1) = std::nan("");
  absl::StatusOr<v1::StereoCalibration> c = CalibrationFromOpenCv(k, cv::Mat(), k, cv::Mat(), r, bad_t);
  EXPECT_NE(c.status().message().find("T: values must be finite"), std::string::npos) << c.status();
  c = CalibrationFromOpenCv(k, cv::Mat(), k, cv::Mat(), cv::Mat::eye(2, 2, CV_64F), t);
  EXPECT_NE(c.status().message().find("R: expected 9 values"), std::string::npos) << c.status();
  // And back to matrices.
  const CalibrationMatrices m = ToOpenCv(*CalibrationFromOpenCv(k, cv::Mat(), k, cv::Mat(), r, t));
  EXPECT_EQ(cv::norm(m.k1, k, cv::NORM_INF), 0);
  EXPECT_EQ(cv::norm(m.t, t, cv::NORM_INF), 0);
  EXPECT_EQ(m.d1.total(), 0u);

  // Counts that do not fit the model.
  OpenCvCameraModel fisheye;
  fisheye.distortion_model = v1::DISTORTION_MODEL_EQUIDISTANT;
  const cv::Mat d5 = cv::Mat::zeros(1, 5, CV_64F), d4 = cv::Mat::zeros(1, 4, CV_64F);
  c = CalibrationFromOpenCv(k, d5, k, d4, r, t, fisheye);
  EXPECT_NE(c.status().message().find("D1: expected 4 coefficients"), std::string::npos) << c.status();
  c = CalibrationFromOpenCv(k, d4, k, d4, r, t, fisheye);
  ASSERT_TRUE(c.ok()) << c.status();
  EXPECT_EQ(c->right().distortion_model(), v1::DISTORTION_MODEL_EQUIDISTANT);
  OpenCvCameraModel half;
  half.image_size = cv::Size(640, 0);
  c = CalibrationFromOpenCv(k, cv::Mat(), k, cv::Mat(), r, t, half);
  EXPECT_NE(c.status().message().find("image_size: 640x0"), std::string::npos) << c.status();
}

}  // namespace
}  // namespace depth::client
