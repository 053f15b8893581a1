// Runs <build>/bin/depthctl as a subprocess against the in-process fake.
#include <sys/wait.h>

#include <cstdio>
#include <filesystem>

#include <gtest/gtest.h>
#include <opencv2/core.hpp>
#include <opencv2/imgcodecs.hpp>
#include <opencv2/videoio.hpp>

#include "absl/strings/str_cat.h"
#include "absl/strings/str_format.h"
#include "client/map_io.h"
#include "tests/client/fake_depth_service.h"
#include "tests/support/fixtures.h"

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
    dir_ = fs::path(::testing::TempDir()) /
           ::testing::UnitTest::GetInstance()->current_test_info()->name();
    fs::remove_all(dir_);
    fs::create_directories(dir_);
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
  for (const char* command : {"stereo", "mono", "stream", "bench", "health", "info"}) {
    const CliRun run = Depthctl(absl::StrCat(command, " --help"));
    EXPECT_EQ(run.exit_code, 0) << command;
    EXPECT_TRUE(Contains(run.output, absl::StrCat("Usage: depthctl ", command))) << run.output;
    EXPECT_TRUE(Contains(run.output, "--server")) << run.output;
  }
}

}  // namespace
}  // namespace depth::client
