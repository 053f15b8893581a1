// Runs <build>/bin/depthctl as a subprocess against the in-process fake.
#include <sys/wait.h>

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <iterator>
#include <limits>
#include <string>

#include <gtest/gtest.h>
#include <opencv2/core.hpp>
#include <opencv2/imgcodecs.hpp>
#include <opencv2/videoio.hpp>

#include "absl/strings/str_cat.h"
#include "absl/strings/str_format.h"
#include "client/calibration_files.h"
#include "client/client_options.h"
#include "client/map_io.h"
#include "client/stereo_stream.h"
#include "tests/client/fake_depth_service.h"
#include "tests/support/fixtures.h"
#include "tests/support/test_directory.h"

namespace depth::client {
namespace {

namespace fs = std::filesystem;
using testing::FakeDepthService;
using testing::FakeServer;

constexpr int kWidth = 48;
constexpr int kHeight = 32;

struct CliRun {
  int exit_code;
  std::string output;  // stdout and stderr.
};

CliRun Depthctl(const std::string& args) {
  const std::string command =
      absl::StrCat(::depth::testing::BuiltBinary("depthctl"), " ", args, " 2>&1");
  FILE* pipe = popen(command.c_str(), "r");
  std::string output;
  char buffer[4096];
  while (size_t n = fread(buffer, 1, sizeof(buffer), pipe)) output.append(buffer, n);
  const int status = pclose(pipe);
  return {WIFEXITED(status) ? WEXITSTATUS(status) : -1, output};
}

bool Contains(const std::string& text, const std::string& part) {
  return text.find(part) != std::string::npos;
}

class DepthctlTest : public ::testing::Test {
 protected:
  void SetUp() override {
    dir_ = depth::testing::FreshTestDirectory();
    left_ = WriteImage("left.png", 10);
    right_ = WriteImage("right.png", 20);
  }

  std::string WriteImage(const std::string& name, int value) {
    const std::string path = (dir_ / name).string();
    EXPECT_TRUE(cv::imwrite(path, cv::Mat(kHeight, kWidth, CV_8UC3, cv::Scalar::all(value))));
    return path;
  }

  std::string Server() const { return "--server=" + server_.address(); }
  std::string Out(const std::string& sub) const { return (dir_ / sub).string(); }

  cv::Mat Pfm(const std::string& path) {
    absl::StatusOr<cv::Mat> map = ReadPfm(path);
    EXPECT_TRUE(map.ok()) << map.status();
    return map.ok() ? *map : cv::Mat();
  }

  FakeServer server_;
  fs::path dir_;
  std::string left_, right_;
};

TEST_F(DepthctlTest, StereoWritesEveryMap) {
  const CliRun run = Depthctl(absl::StrCat("stereo ", Server(), " --left=", left_, " --right=", right_,
                                        " --out_dir=", Out("out"), " --iters=5"));
  ASSERT_EQ(run.exit_code, 0) << run.output;
  EXPECT_TRUE(Contains(run.output, "size=48x32 engine=fake")) << run.output;
  EXPECT_TRUE(Contains(run.output, "iterations=5")) << run.output;
  const cv::Mat disparity = FakeDepthService::Disparity(kWidth, kHeight);
  EXPECT_EQ(cv::norm(Pfm(Out("out/disparity.pfm")), disparity, cv::NORM_INF), 0);
  EXPECT_EQ(cv::norm(Pfm(Out("out/confidence.pfm")),
                     FakeDepthService::Confidence(kWidth, kHeight), cv::NORM_INF), 0);
  for (const char* name : {"scaled_mono_left", "scaled_mono_right", "mono_left", "mono_right"}) {
    EXPECT_EQ(Pfm(Out(absl::StrCat("out/", name, ".pfm"))).size(), disparity.size()) << name;
  }
  EXPECT_FALSE(fs::exists(Out("out/depth.pfm")));
  EXPECT_EQ(cv::norm(*ReadPng16(Out("out/disparity.png")), disparity, cv::NORM_INF), 0);
  EXPECT_EQ(cv::imread(Out("out/disparity_color.png")).size(), disparity.size());
  // Files travel as their encoded bytes.
  EXPECT_EQ(server_.service().stereo_requests().at(0).left().format(), v1::PIXEL_FORMAT_ENCODED);
  EXPECT_EQ(server_.service().stereo_requests().at(0).options().outputs_size(), 6);
}

TEST_F(DepthctlTest, StereoSendsMonoMapsAndReturnsDepth) {
  const cv::Mat mono(kHeight, kWidth, CV_32FC1, cv::Scalar(0.5));
  ASSERT_TRUE(WritePfm(Out("ml.pfm"), mono).ok());
  ASSERT_TRUE(WritePfm(Out("mr.pfm"), mono).ok());
  const CliRun run = Depthctl(absl::StrCat(
      "stereo ", Server(), " --left=", left_, " --right=", right_, " --out_dir=", Out("out"),
      " --mono_left=", Out("ml.pfm"), " --mono_right=", Out("mr.pfm"),
      " --focal_baseline=16 --encoding=float16"));
  ASSERT_EQ(run.exit_code, 0) << run.output;
  EXPECT_EQ(cv::norm(Pfm(Out("out/scaled_mono_left.pfm")), 10 * mono, cv::NORM_INF), 0);
  EXPECT_LE(cv::norm(Pfm(Out("out/depth.pfm")),
                     16.0 / FakeDepthService::Disparity(kWidth, kHeight), cv::NORM_INF), 0.02);
}

TEST_F(DepthctlTest, StereoScoresAgainstGroundTruth) {
  // Even columns exact, odd ones (confidence 0.75) off by 5, first row unknown.
  cv::Mat gt(kHeight, kWidth, CV_8UC1);
  for (int y = 0; y < kHeight; ++y)
    for (int x = 0; x < kWidth; ++x) gt.at<uint8_t>(y, x) = y == 0 ? 0 : (1 + x % 16 + (x % 2) * 5) * 2;
  ASSERT_TRUE(cv::imwrite(Out("gt.png"), gt));
  const CliRun run = Depthctl(absl::StrCat("stereo ", Server(), " --left=", left_, " --right=", right_,
                                        " --out_dir=", Out("out"), " --gt=", Out("gt.png"),
                                        " --gt_scale=2"));
  ASSERT_EQ(run.exit_code, 0) << run.output;
  EXPECT_TRUE(Contains(run.output, absl::StrFormat("gt_pixels=%d bad2=50.00%% bad2_confident=100.00%% "
                                                   "confident_coverage=50.00%%", (kHeight - 1) * kWidth)))
      << run.output;
}

TEST_F(DepthctlTest, Mono) {
  const CliRun run = Depthctl(absl::StrCat("mono ", Server(), " --image=", left_, " --out_dir=", Out("m")));
  ASSERT_EQ(run.exit_code, 0) << run.output;
  EXPECT_EQ(cv::norm(Pfm(Out("m/mono.pfm")), FakeDepthService::MonoLeft(kWidth, kHeight),
                     cv::NORM_INF), 0);
  EXPECT_EQ(cv::imread(Out("m/mono_color.png")).size(), cv::Size(kWidth, kHeight));
}

TEST_F(DepthctlTest, StreamImageGlobsOneFolderPerFrame) {
  fs::create_directories(dir_ / "seq");
  for (int i = 0; i < 5; ++i) {
    WriteImage(absl::StrFormat("seq/l%02d.png", i), i);
    WriteImage(absl::StrFormat("seq/r%02d.png", i), i);
  }
  const std::string globs = absl::StrCat(" --left_glob='", Out("seq/l*.png"), "' --right_glob='",
                                         Out("seq/r*.png"), "'");
  CliRun run = Depthctl(absl::StrCat("stream ", Server(), globs, " --out_dir=", Out("s"), " --window=2"));
  ASSERT_EQ(run.exit_code, 0) << run.output;
  EXPECT_TRUE(Contains(run.output, "frames=5 fps=")) << run.output;
  EXPECT_TRUE(Contains(run.output, "dropped=0")) << run.output;
  for (int i = 0; i < 5; ++i) {
    EXPECT_TRUE(fs::exists(Out(absl::StrFormat("s/%06d/disparity.pfm", i)))) << i;
    EXPECT_TRUE(fs::exists(Out(absl::StrFormat("s/%06d/disparity_color.png", i)))) << i;
  }

  run = Depthctl(absl::StrCat("stream ", Server(), globs, " --out_dir=", Out("latest"),
                              " --policy=latest"));
  ASSERT_EQ(run.exit_code, 0) << run.output;
  EXPECT_TRUE(Contains(run.output, "frames=5 ")) << run.output;
  EXPECT_TRUE(Contains(run.output, "dropped=2")) << run.output;
  EXPECT_TRUE(fs::exists(Out("latest/000002/disparity.pfm")));
  EXPECT_FALSE(fs::exists(Out("latest/000001")));
}

TEST_F(DepthctlTest, StreamSideBySideVideo) {
  const std::string video = Out("sbs.avi");
  {
    cv::VideoWriter writer(video, cv::VideoWriter::fourcc('M', 'J', 'P', 'G'), 10,
                           cv::Size(2 * kWidth, kHeight));
    if (!writer.isOpened()) GTEST_SKIP() << "this OpenCV cannot write MJPG video";
    for (int i = 0; i < 3; ++i) writer.write(cv::Mat(kHeight, 2 * kWidth, CV_8UC3, cv::Scalar::all(40 * i)));
  }
  const CliRun run = Depthctl(absl::StrCat("stream ", Server(), " --video=", video, " --out_dir=", Out("v")));
  ASSERT_EQ(run.exit_code, 0) << run.output;
  EXPECT_TRUE(Contains(run.output, "frames=3 ")) << run.output;
  EXPECT_EQ(Pfm(Out("v/000002/disparity.pfm")).size(), cv::Size(kWidth, kHeight));
  EXPECT_EQ(server_.service().stream_frames(), 3);
}

TEST_F(DepthctlTest, BenchCountsRequestsAndErrorsByCode) {
  server_.service().FailNext(3, grpc::StatusCode::RESOURCE_EXHAUSTED, "queue full");
  const CliRun run = Depthctl(absl::StrCat("bench ", Server(), " --left=", left_, " --right=", right_,
                                        " --concurrency=4 --requests=20"));
  ASSERT_EQ(run.exit_code, 0) << run.output;
  EXPECT_TRUE(Contains(run.output, "error_code=RESOURCE_EXHAUSTED count=3")) << run.output;
  EXPECT_TRUE(Contains(run.output, "requests=20 errors=3 throughput=")) << run.output;
  EXPECT_TRUE(Contains(run.output, "p99_ms=")) << run.output;
  EXPECT_EQ(server_.service().calls(), 20);
}

TEST_F(DepthctlTest, PriorityAndClientIdReachTheServer) {
  const CliRun run = Depthctl(absl::StrCat("stereo ", Server(), " --left=", left_, " --right=",
                                        right_, " --out_dir=", Out("out"),
                                        " --priority=background --client_id=robot-7"));
  ASSERT_EQ(run.exit_code, 0) << run.output;
  ASSERT_EQ(server_.service().stereo_requests().size(), 1u);
  EXPECT_EQ(server_.service().stereo_requests()[0].options().priority(),
            v1::PRIORITY_BACKGROUND);
  EXPECT_EQ(server_.service().client_ids(), std::vector<std::string>{"robot-7"});
  const CliRun bad = Depthctl(absl::StrCat("bench ", Server(), " --left=", left_, " --right=",
                                        right_, " --requests=1 --priority=urgent"));
  EXPECT_EQ(bad.exit_code, 2);
  EXPECT_TRUE(Contains(bad.output, "--priority must be high, normal or background")) << bad.output;
}

TEST_F(DepthctlTest, BenchForADuration) {
  const CliRun run = Depthctl(absl::StrCat("bench ", Server(), " --left=", left_, " --right=", right_,
                                        " --concurrency=2 --duration_s=0.5"));
  ASSERT_EQ(run.exit_code, 0) << run.output;
  EXPECT_TRUE(Contains(run.output, "errors=0 throughput=")) << run.output;
  EXPECT_GT(server_.service().calls(), 0);
}

TEST_F(DepthctlTest, HealthExitsZeroOnlyWhenServing) {
  CliRun run = Depthctl("health " + Server());
  EXPECT_EQ(run.exit_code, 0) << run.output;
  EXPECT_TRUE(Contains(run.output, "SERVING")) << run.output;
  server_.SetServing(false);
  run = Depthctl("health " + Server());
  EXPECT_EQ(run.exit_code, 1) << run.output;
  EXPECT_TRUE(Contains(run.output, "NOT_SERVING")) << run.output;
}

TEST_F(DepthctlTest, InfoPrintsTheServerInfo) {
  const CliRun run = Depthctl("info " + Server());
  ASSERT_EQ(run.exit_code, 0) << run.output;
  EXPECT_TRUE(Contains(run.output, "version: fake-1.0")) << run.output;
  EXPECT_TRUE(Contains(run.output, "engine: fake")) << run.output;
  EXPECT_TRUE(Contains(run.output, "pool stereo: workers 2")) << run.output;
}

TEST(DepthctlTlsTest, ConnectsWithMutualTlsFlags) {
  FakeServer server(testing::MutualTlsCredentials());
  const std::string tls = absl::StrCat(
      " --tls --tls_ca=", testing::TlsFile("ca.pem"), " --tls_cert=", testing::TlsFile("client.pem"),
      " --tls_key=", testing::TlsFile("client.key"), " --tls_server_name=depth-server.test");
  const CliRun run = Depthctl(absl::StrCat("info --server=", server.address(), tls, " --token=t"));
  ASSERT_EQ(run.exit_code, 0) << run.output;
  EXPECT_TRUE(Contains(run.output, "version: fake-1.0")) << run.output;
  EXPECT_EQ(server.service().authorizations(), std::vector<std::string>{"Bearer t"});
}

TEST(DepthctlTlsTest, TokenFileKeepsTheSecretOutOfTheCommandLine) {
  FakeServer server(testing::MutualTlsCredentials());
  const std::filesystem::path dir = depth::testing::FreshTestDirectory();
  const std::string token_file = (dir / "token").string();
  std::ofstream(token_file) << "  file-secret\n";
  const std::string tls = absl::StrCat(
      " --tls --tls_ca=", testing::TlsFile("ca.pem"), " --tls_cert=", testing::TlsFile("client.pem"),
      " --tls_key=", testing::TlsFile("client.key"), " --tls_server_name=depth-server.test");
  CliRun run = Depthctl(absl::StrCat("info --server=", server.address(), tls,
                                     " --token_file=", token_file));
  ASSERT_EQ(run.exit_code, 0) << run.output;
  EXPECT_EQ(server.service().authorizations(), std::vector<std::string>{"Bearer file-secret"});

  run = Depthctl(absl::StrCat("info --server=", server.address(), tls, " --token=t --token_file=",
                              token_file));
  EXPECT_EQ(run.exit_code, 2) << run.output;
  EXPECT_TRUE(Contains(run.output, "give --token or --token_file, not both")) << run.output;
  run = Depthctl(absl::StrCat("info --server=", server.address(), tls, " --token_file=",
                              (dir / "missing").string()));
  EXPECT_EQ(run.exit_code, 2) << run.output;
  EXPECT_TRUE(Contains(run.output, "--token_file: ")) << run.output;
  EXPECT_TRUE(Contains(run.output, "missing")) << run.output;
}

TEST_F(DepthctlTest, UnreachableServerIsNamed) {
  const CliRun run = Depthctl("info --server=127.0.0.1:1 --retries=1");
  EXPECT_EQ(run.exit_code, 1);
  EXPECT_TRUE(Contains(run.output, "UNAVAILABLE")) << run.output;
  EXPECT_TRUE(Contains(run.output, "127.0.0.1:1")) << run.output;
}

TEST_F(DepthctlTest, MissingFileIsNamed) {
  const CliRun run = Depthctl(absl::StrCat("stereo ", Server(), " --left=", Out("nope.png"),
                                        " --right=", right_, " --out_dir=", Out("out")));
  EXPECT_EQ(run.exit_code, 1);
  EXPECT_TRUE(Contains(run.output, Out("nope.png"))) << run.output;
}

TEST_F(DepthctlTest, RejectedRequestShowsCodeAndMessage) {
  server_.service().FailNext(1, grpc::StatusCode::INVALID_ARGUMENT, "left and right differ");
  const CliRun run = Depthctl(absl::StrCat("stereo ", Server(), " --left=", left_, " --right=", right_,
                                        " --out_dir=", Out("out")));
  EXPECT_EQ(run.exit_code, 1);
  EXPECT_TRUE(Contains(run.output, "INVALID_ARGUMENT")) << run.output;
  EXPECT_TRUE(Contains(run.output, "left and right differ")) << run.output;
}

TEST_F(DepthctlTest, UsageErrorsExitTwo) {
  EXPECT_EQ(Depthctl("").exit_code, 2);
  EXPECT_EQ(Depthctl("frobnicate").exit_code, 2);
  EXPECT_EQ(Depthctl("stereo --left=a").exit_code, 2);  // No --server.
  const CliRun misplaced = Depthctl("mono " + Server() + " --image=a --out_dir=b --left=c");
  EXPECT_EQ(misplaced.exit_code, 2);
  EXPECT_TRUE(Contains(misplaced.output, "--left not used by 'mono'")) << misplaced.output;
}

TEST_F(DepthctlTest, EveryCommandHasHelp) {
  for (const char* command : {"stereo", "mono", "stream", "bench", "eval", "health", "info"}) {
    const CliRun run = Depthctl(absl::StrCat(command, " --help"));
    EXPECT_EQ(run.exit_code, 0) << command;
    EXPECT_TRUE(Contains(run.output, absl::StrCat("Usage: depthctl ", command))) << run.output;
    EXPECT_TRUE(Contains(run.output, "--server")) << run.output;
  }
  const CliRun calibrate = Depthctl("calibrate --help");
  EXPECT_EQ(calibrate.exit_code, 0);
  EXPECT_TRUE(Contains(calibrate.output, "--board")) << calibrate.output;
  EXPECT_FALSE(Contains(calibrate.output, "--server")) << calibrate.output;
}

// The default that `help` (a command's --help text) gives for --`flag`.
std::string HelpDefault(const std::string& help, const std::string& flag) {
  const size_t line = help.find("  --" + flag + "  ");
  if (line == std::string::npos) return "(no --" + flag + ")";
  const size_t start = help.find("(default: \"", line) + 11;
  return help.substr(start, help.find("\")\n", start) - start);
}

TEST_F(DepthctlTest, FlagDefaultsAreTheLibraryOptionsDefaults) {
  const ClientOptions client;
  const std::string stereo = Depthctl("stereo --help").output;
  EXPECT_EQ(HelpDefault(stereo, "deadline_ms"), std::to_string(client.deadline_ms)) << stereo;
  EXPECT_EQ(HelpDefault(stereo, "retries"), std::to_string(client.retry.max_attempts));
  EXPECT_EQ(HelpDefault(stereo, "keepalive_ms"), std::to_string(client.keepalive_time_ms));
  EXPECT_EQ(HelpDefault(stereo, "max_message_mb"),
            std::to_string(client.max_receive_message_bytes >> 20));
  EXPECT_EQ(HelpDefault(stereo, "encoding"), "float32");
  EXPECT_EQ(HelpDefault(Depthctl("stream --help").output, "window"),
            std::to_string(StreamOptions().window));
}

// A rectified Middlebury-style calib.txt for the 48x32 test images: fx 20,
// doffs 2, baseline 500 mm.
constexpr char kMiddleburyCalib[] =
    "cam0=[20 0 24; 0 20 16; 0 0 1]\ncam1=[20 0 26; 0 20 16; 0 0 1]\ndoffs=2\n"
    "baseline=500\nwidth=48\nheight=32\nndisp=64\n";

cv::Mat ExpectedDepth() {
  cv::Mat depth = FakeDepthService::Disparity(kWidth, kHeight) + 2.0;
  return 10.0 / depth;  // 20 px x 0.5 m / (d + doffs)
}

struct Ply {
  int64_t vertices = -1;
  std::string body;
};

Ply ReadPly(const std::string& path) {
  std::ifstream file(path, std::ios::binary);
  std::string text((std::istreambuf_iterator<char>(file)), std::istreambuf_iterator<char>());
  Ply ply;
  const size_t end = text.find("end_header\n");
  const size_t count = text.find("element vertex ");
  if (end == std::string::npos || count == std::string::npos) return ply;
  ply.vertices = std::stoll(text.substr(count + 15));
  ply.body = text.substr(end + 11);
  return ply;
}

TEST_F(DepthctlTest, StereoWithRectifiedCalibWritesMetricDepthMillimetresAndPoints) {
  std::ofstream(Out("calib.txt")) << kMiddleburyCalib;
  const CliRun run = Depthctl(absl::StrCat("stereo ", Server(), " --left=", left_, " --right=", right_,
                                           " --out_dir=", Out("out"), " --calib=", Out("calib.txt")));
  ASSERT_EQ(run.exit_code, 0) << run.output;
  const v1::StereoRequest request = server_.service().stereo_requests().at(0);
  ASSERT_TRUE(request.has_calibration());
  EXPECT_TRUE(request.calibration().rectified());
  EXPECT_DOUBLE_EQ(request.calibration().translation(0), -0.5);  // Millimetres to metres.
  const auto& outputs = request.options().outputs();
  EXPECT_NE(std::find(outputs.begin(), outputs.end(), v1::OUTPUT_DEPTH), outputs.end());
  EXPECT_NE(std::find(outputs.begin(), outputs.end(), v1::OUTPUT_POINT_CLOUD), outputs.end());

  EXPECT_LE(cv::norm(Pfm(Out("out/depth.pfm")), ExpectedDepth(), cv::NORM_INF), 1e-6);
  const cv::Mat mm = cv::imread(Out("out/depth_mm.png"), cv::IMREAD_UNCHANGED);
  ASSERT_EQ(mm.type(), CV_16UC1);
  EXPECT_EQ(mm.at<uint16_t>(0, 0), static_cast<uint16_t>(std::lround(ExpectedDepth().at<float>(0, 0) * 1000)));
  EXPECT_EQ(mm.at<uint16_t>(5, 15), static_cast<uint16_t>(std::lround(ExpectedDepth().at<float>(5, 15) * 1000)));
  const Ply ply = ReadPly(Out("out/points.ply"));
  ASSERT_EQ(ply.vertices, kWidth * kHeight);
  ASSERT_EQ(ply.body.size(), size_t(kWidth * kHeight * 15));
  float first[3];
  std::memcpy(first, ply.body.data(), sizeof(first));
  EXPECT_FLOAT_EQ(first[2], ExpectedDepth().at<float>(0, 0));
  EXPECT_FLOAT_EQ(first[0], -24 * first[2] / 20);  // (x - cx) Z / fx at x = 0.
  // Colours of the (rectified) left image, which is gray 10.
  EXPECT_EQ(ply.body.substr(12, 3), std::string(3, '\x0a'));
  EXPECT_TRUE(Contains(run.output, absl::StrCat("points=", kWidth * kHeight))) << run.output;
}

TEST_F(DepthctlTest, StereoWithRawOpenCvCalibColoursPointsThroughTheRectification) {
  {
    cv::FileStorage fs(Out("calib.yml"), cv::FileStorage::WRITE);
    const cv::Mat k = (cv::Mat_<double>(3, 3) << 20, 0, 24, 0, 20, 16, 0, 0, 1);
    fs << "K1" << k << "D1" << cv::Mat::zeros(1, 5, CV_64F) << "K2" << k << "D2"
       << cv::Mat::zeros(1, 5, CV_64F) << "R" << cv::Mat::eye(3, 3, CV_64F) << "T"
       << (cv::Mat_<double>(3, 1) << -0.5, 0, 0);
  }
  // A left image whose colours show where they come from.
  cv::Mat left(kHeight, kWidth, CV_8UC3);
  for (int y = 0; y < kHeight; ++y)
    for (int x = 0; x < kWidth; ++x) left.at<cv::Vec3b>(y, x) = cv::Vec3b(x, y, 200);
  ASSERT_TRUE(cv::imwrite(Out("left_xy.png"), left));
  const CliRun run = Depthctl(absl::StrCat("stereo ", Server(), " --left=", Out("left_xy.png"),
                                           " --right=", right_, " --out_dir=", Out("out"),
                                           " --calib=", Out("calib.yml"), " --max_disparity=128"));
  ASSERT_EQ(run.exit_code, 0) << run.output;
  const v1::StereoRequest request = server_.service().stereo_requests().at(0);
  EXPECT_FALSE(request.calibration().rectified());
  EXPECT_EQ(request.options().max_disparity(), 128u);
  // The unit of an OpenCV file that does not say it is unknown: no millimetre PNG.
  EXPECT_TRUE(fs::exists(Out("out/depth.pfm")));
  EXPECT_FALSE(fs::exists(Out("out/depth_mm.png")));
  const Ply ply = ReadPly(Out("out/points.ply"));
  ASSERT_EQ(ply.vertices, kWidth * kHeight);
  // The fake's rectification is the identity: vertex (y=3, x=7) is pixel (7, 3), as RGB.
  const size_t vertex = (3 * kWidth + 7) * 15;
  EXPECT_EQ(static_cast<uint8_t>(ply.body[vertex + 12]), 200);
  EXPECT_EQ(static_cast<uint8_t>(ply.body[vertex + 13]), 3);
  EXPECT_EQ(static_cast<uint8_t>(ply.body[vertex + 14]), 7);
}

TEST_F(DepthctlTest, StereoOutputsFlagAsksForExactlyThoseAndWritesTheRightView) {
  const CliRun run = Depthctl(absl::StrCat(
      "stereo ", Server(), " --left=", left_, " --right=", right_, " --out_dir=", Out("out"),
      " --outputs=disparity,disparity_right,stereo_confidence --min_confidence=0.3"));
  ASSERT_EQ(run.exit_code, 0) << run.output;
  const v1::StereoRequest request = server_.service().stereo_requests().at(0);
  ASSERT_EQ(request.options().outputs_size(), 3);
  EXPECT_EQ(request.options().outputs(1), v1::OUTPUT_DISPARITY_RIGHT);
  EXPECT_FLOAT_EQ(request.options().min_confidence(), 0.3f);
  const cv::Mat disparity = FakeDepthService::Disparity(kWidth, kHeight);
  EXPECT_EQ(cv::norm(Pfm(Out("out/disparity_right.pfm")), disparity + 0.5, cv::NORM_INF), 0);
  EXPECT_EQ(cv::norm(Pfm(Out("out/stereo_confidence.pfm")),
                     FakeDepthService::Confidence(kWidth, kHeight) * 0.5, cv::NORM_INF), 0);
  EXPECT_TRUE(fs::exists(Out("out/disparity.pfm")));
  EXPECT_FALSE(fs::exists(Out("out/confidence.pfm")));
  EXPECT_FALSE(fs::exists(Out("out/mono_left.pfm")));
}

TEST_F(DepthctlTest, BadOutputNamesAndCalibFilesAreNamed) {
  const std::string pair = absl::StrCat(" --left=", left_, " --right=", right_, " --out_dir=", Out("o"));
  CliRun run = Depthctl(absl::StrCat("stereo ", Server(), pair, " --outputs=disparity,depht"));
  EXPECT_EQ(run.exit_code, 2) << run.output;
  EXPECT_TRUE(Contains(run.output, "--outputs: unknown output 'depht'")) << run.output;
  EXPECT_TRUE(Contains(run.output, "point_cloud")) << run.output;  // The known names.
  std::ofstream(Out("bad.txt")) << "cam0=[20 0 24; 0 20 16; 0 0 1]\ncam1=[20 0 26; 0 20 16; 0 0 1]\n";
  run = Depthctl(absl::StrCat("stereo ", Server(), pair, " --calib=", Out("bad.txt")));
  EXPECT_EQ(run.exit_code, 1) << run.output;
  EXPECT_TRUE(Contains(run.output, Out("bad.txt"))) << run.output;
  EXPECT_TRUE(Contains(run.output, "no baseline entry")) << run.output;
  EXPECT_EQ(server_.service().calls(), 0);
}

TEST_F(DepthctlTest, StreamWithCalibSendsItOnceAndWritesPointsPerFrame) {
  fs::create_directories(dir_ / "seq");
  for (int i = 0; i < 3; ++i) {
    WriteImage(absl::StrFormat("seq/l%02d.png", i), 10 * i);
    WriteImage(absl::StrFormat("seq/r%02d.png", i), 10 * i);
  }
  std::ofstream(Out("calib.txt")) << kMiddleburyCalib;
  const CliRun run = Depthctl(absl::StrCat("stream ", Server(), " --left_glob='", Out("seq/l*.png"),
                                           "' --right_glob='", Out("seq/r*.png"), "' --out_dir=",
                                           Out("s"), " --calib=", Out("calib.txt")));
  ASSERT_EQ(run.exit_code, 0) << run.output;
  const std::vector<v1::StereoRequest> sent = server_.service().stream_requests();
  ASSERT_EQ(sent.size(), 3u);
  EXPECT_TRUE(sent[0].has_calibration());
  EXPECT_FALSE(sent[2].has_calibration());
  for (int i = 0; i < 3; ++i) {
    EXPECT_LE(cv::norm(Pfm(Out(absl::StrFormat("s/%06d/depth.pfm", i))), ExpectedDepth(),
                       cv::NORM_INF), 1e-6) << i;
    EXPECT_TRUE(fs::exists(Out(absl::StrFormat("s/%06d/depth_mm.png", i)))) << i;
    const Ply ply = ReadPly(Out(absl::StrFormat("s/%06d/points.ply", i)));
    ASSERT_EQ(ply.vertices, kWidth * kHeight) << i;
    // Each frame coloured by its own left image.
    EXPECT_EQ(static_cast<uint8_t>(ply.body[12]), 10 * i) << i;
  }
}

// OpenCV's 13 chessboard pairs (opencv-doc), plus one pair without a board.
TEST_F(DepthctlTest, CalibrateOpenCvChessboardPairs) {
  const fs::path data = "/usr/share/doc/opencv-doc/examples/data";
  if (!fs::exists(data / "left01.jpg")) GTEST_SKIP() << "opencv-doc's chessboard pairs are not installed";
  fs::create_directories(dir_ / "l");
  fs::create_directories(dir_ / "r");
  int pairs = 0;
  for (int i = 1; i <= 14; ++i) {
    const std::string name = absl::StrFormat("%02d.jpg", i);
    if (!fs::exists(data / ("left" + name))) continue;
    fs::copy_file(data / ("left" + name), dir_ / "l" / name);
    fs::copy_file(data / ("right" + name), dir_ / "r" / name);
    ++pairs;
  }
  ASSERT_TRUE(cv::imwrite(Out("l/99.jpg"), cv::Mat(480, 640, CV_8UC3, cv::Scalar::all(128))));
  ASSERT_TRUE(cv::imwrite(Out("r/99.jpg"), cv::Mat(480, 640, CV_8UC3, cv::Scalar::all(128))));
  const CliRun run = Depthctl(absl::StrCat("calibrate --left_glob='", Out("l/*.jpg"),
                                           "' --right_glob='", Out("r/*.jpg"),
                                           "' --board=9x6 --square=0.025 --out=", Out("calib.yml")));
  ASSERT_EQ(run.exit_code, 0) << run.output;
  EXPECT_TRUE(Contains(run.output, "skipped 99.jpg / 99.jpg: no 9x6 chessboard in the left image"))
      << run.output;
  EXPECT_TRUE(Contains(run.output, "view=01.jpg,01.jpg rms_left_px=")) << run.output;
  EXPECT_TRUE(Contains(run.output, absl::StrCat("pairs=", pairs, " skipped=1"))) << run.output;
  absl::StatusOr<CalibrationFile> file = ReadCalibrationFile(Out("calib.yml"));
  ASSERT_TRUE(file.ok()) << file.status();
  EXPECT_EQ(file->length_unit, kMetres);
  EXPECT_EQ(file->calibration.image_width(), 640u);
  EXPECT_EQ(file->calibration.image_height(), 480u);
  ASSERT_TRUE(file->rms_reprojection_error_px.has_value());
  // Sub-pixel corners on a well-lit board: a fraction of a pixel.
  EXPECT_LT(*file->rms_reprojection_error_px, 1.0) << run.output;
  const auto& t = file->calibration.translation();
  const double baseline = std::sqrt(t[0] * t[0] + t[1] * t[1] + t[2] * t[2]);
  // The sample rig's cameras sit a few centimetres apart, right of each other.
  EXPECT_GT(baseline, 0.05) << run.output;
  EXPECT_LT(baseline, 0.12) << run.output;
  EXPECT_LT(t[0], 0);
  EXPECT_GT(file->calibration.left().fx(), 400);
  EXPECT_EQ(file->calibration.left().distortion_size(), 5);

  const CliRun bad = Depthctl(absl::StrCat("calibrate --left_glob='", Out("l/*.jpg"),
                                           "' --right_glob='", Out("r/*.jpg"), "' --board=9"));
  EXPECT_EQ(bad.exit_code, 2) << bad.output;
}

// The fake's disparity 1 + x % 16 against a ground truth equal to it on even
// columns and 2.5 px off on odd ones, first row unknown.
cv::Mat EvalGroundTruth(float unknown) {
  cv::Mat gt = FakeDepthService::Disparity(kWidth, kHeight);
  for (int y = 0; y < kHeight; ++y)
    for (int x = 1; x < kWidth; x += 2) gt.at<float>(y, x) += 2.5f;
  gt.row(0).setTo(unknown);
  return gt;
}

TEST_F(DepthctlTest, EvalScoresMiddleburyAndKittiFolders) {
  const std::string expected = absl::StrFormat(
      "gt_pixels=%d density=100.00%% bad1=50.00%% bad2=50.00%% bad3=0.00%% epe=1.250 d1=0.00%%",
      (kHeight - 1) * kWidth);
  // Middlebury 2014: two scenes, inf = unknown.
  for (const char* scene : {"mb/SceneB", "mb/SceneA"}) {
    fs::create_directories(dir_ / scene);
    fs::copy_file(left_, dir_ / scene / "im0.png");
    fs::copy_file(right_, dir_ / scene / "im1.png");
    ASSERT_TRUE(WritePfm(Out(absl::StrCat(scene, "/disp0GT.pfm")),
                         EvalGroundTruth(std::numeric_limits<float>::infinity())).ok());
    std::ofstream(Out(absl::StrCat(scene, "/calib.txt"))) << kMiddleburyCalib;
  }
  CliRun run = Depthctl(absl::StrCat("eval ", Server(), " --dataset=", Out("mb"), " --format=middlebury"));
  ASSERT_EQ(run.exit_code, 0) << run.output;
  EXPECT_TRUE(Contains(run.output, absl::StrCat("pair=SceneA size=48x32 ", expected))) << run.output;
  EXPECT_LT(run.output.find("pair=SceneA"), run.output.find("pair=SceneB")) << run.output;
  EXPECT_TRUE(Contains(run.output, absl::StrCat("pairs=2 ", expected.substr(0, 10)))) << run.output;
  // Pooled over both scenes: twice the pixels, the same rates.
  EXPECT_TRUE(Contains(run.output, absl::StrFormat("pairs=2 gt_pixels=%d density=100.00%% bad1=50.00%%",
                                                   2 * (kHeight - 1) * kWidth))) << run.output;
  // The hole policy is stated; per-image means beside the pooled figures.
  EXPECT_TRUE(Contains(run.output, "eval format=middlebury pairs=2: figures over the pixels with "
                                   "ground truth; a pixel without an estimate counts as disparity 0"))
      << run.output;
  EXPECT_TRUE(Contains(run.output, "mean_pairs=2 mean_density=100.00% mean_bad1=50.00% "
                                   "mean_bad2=50.00% mean_bad3=0.00% mean_epe=1.250"))
      << run.output;
  EXPECT_FALSE(Contains(run.output, "nocc_gt_pixels=")) << run.output;  // no masks here
  // Each scene's ndisp bounds the search; only the disparity is asked for.
  EXPECT_EQ(server_.service().stereo_requests().at(0).options().max_disparity(), 64u);
  EXPECT_EQ(server_.service().stereo_requests().at(0).options().outputs_size(), 1);

  // KITTI 2015: 0 = unknown, disparity x 256.
  for (const char* sub : {"kitti/image_2", "kitti/image_3", "kitti/disp_occ_0"}) {
    fs::create_directories(dir_ / sub);
  }
  fs::copy_file(left_, dir_ / "kitti/image_2/000000_10.png");
  fs::copy_file(right_, dir_ / "kitti/image_3/000000_10.png");
  cv::Mat stored;
  EvalGroundTruth(0).convertTo(stored, CV_16UC1, 256.0);
  ASSERT_TRUE(cv::imwrite(Out("kitti/disp_occ_0/000000_10.png"), stored));
  run = Depthctl(absl::StrCat("eval ", Server(), " --dataset=", Out("kitti"), " --format=kitti"));
  ASSERT_EQ(run.exit_code, 0) << run.output;
  EXPECT_TRUE(Contains(run.output, absl::StrCat("pair=000000_10 size=48x32 ", expected))) << run.output;
  EXPECT_TRUE(Contains(run.output, absl::StrCat("pairs=1 ", expected))) << run.output;
  // disp_noc_0 without the odd (2.5 px off) columns: non-occluded figures beside.
  fs::create_directories(dir_ / "kitti/disp_noc_0");
  for (int x = 1; x < kWidth; x += 2) stored.col(x).setTo(0);
  ASSERT_TRUE(cv::imwrite(Out("kitti/disp_noc_0/000000_10.png"), stored));
  run = Depthctl(absl::StrCat("eval ", Server(), " --dataset=", Out("kitti"), " --format=kitti"));
  ASSERT_EQ(run.exit_code, 0) << run.output;
  const std::string nocc = absl::StrFormat(
      "nocc_gt_pixels=%d nocc_density=100.00%% nocc_bad1=0.00%% nocc_bad2=0.00%%",
      (kHeight - 1) * kWidth / 2);
  EXPECT_TRUE(Contains(run.output, absl::StrCat(expected, " ", nocc))) << run.output;
  EXPECT_TRUE(Contains(run.output, absl::StrCat("nocc_pairs=1 ", nocc))) << run.output;
  EXPECT_TRUE(Contains(run.output, "mean_nocc_pairs=1 mean_nocc_density=100.00% mean_nocc_bad1=0.00%"))
      << run.output;

  EXPECT_EQ(Depthctl(absl::StrCat("eval ", Server(), " --dataset=", Out("kitti"), " --format=eth3d"))
                .exit_code, 2);
  run = Depthctl(absl::StrCat("eval ", Server(), " --dataset=", Out("kitti"), " --format=middlebury"));
  EXPECT_EQ(run.exit_code, 1);
  EXPECT_TRUE(Contains(run.output, "holds no")) << run.output;
}

}  // namespace
}  // namespace depth::client
