// depth_server and depthctl as a user runs them: processes, files on disk,
// outputs compared with the reference fixtures.
#include <gtest/gtest.h>
#include <torch/torch.h>

#include <cstring>
#include <filesystem>

#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>

#include "absl/strings/str_cat.h"
#include "absl/strings/str_format.h"
#include "client/map_io.h"
#include "model/checkpoint/checkpoint.h"
#include "tests/support/aloe.h"
#include "tests/support/fixtures.h"
#include "tests/support/subprocess.h"
#include "tests/support/test_directory.h"

namespace depth {
namespace {

namespace fs = std::filesystem;
using testing::Subprocess;

// A started depth_server with the given extra flags; its address.
struct RunningServer {
  std::unique_ptr<Subprocess> process;
  std::string address;
};

RunningServer StartServer(const std::vector<std::string>& flags) {
  std::vector<std::string> argv = {testing::BuiltBinary("depth_server"), "--host=127.0.0.1",
                                   "--port=0", "--metrics_port=0",
                                   // The tests' pairs are small; 640x480 adds seconds.
                                   "--warmup_sizes=128x64"};
  argv.insert(argv.end(), flags.begin(), flags.end());
  RunningServer server{std::make_unique<Subprocess>(argv), ""};
  const auto port = server.process->WaitForLine("listening on port ([0-9]+)", std::chrono::seconds(300));
  EXPECT_TRUE(port.has_value()) << server.process->output();
  if (port) server.address = "127.0.0.1:" + *port;
  return server;
}

int RunDepthctl(const std::vector<std::string>& args, std::string* output) {
  std::vector<std::string> argv = {testing::BuiltBinary("depthctl")};
  argv.insert(argv.end(), args.begin(), args.end());
  Subprocess ctl(argv);
  const int code = ctl.Wait();
  *output = ctl.output();
  return code;
}

// 1 x 3 x H x W uint8 fixture image saved as an 8-bit PNG.
std::string SavePng(const torch::Tensor& chw, const fs::path& path) {
  torch::Tensor hwc = chw[0].permute({1, 2, 0}).contiguous();
  cv::Mat rgb(int(hwc.size(0)), int(hwc.size(1)), CV_8UC3), bgr;
  std::memcpy(rgb.data, hwc.data_ptr<uint8_t>(), rgb.total() * 3);
  cv::cvtColor(rgb, bgr, cv::COLOR_RGB2BGR);
  EXPECT_TRUE(cv::imwrite(path.string(), bgr));
  return path.string();
}

cv::Mat MapOf(const torch::Tensor& t) {
  torch::Tensor m = t.reshape({t.size(-2), t.size(-1)}).contiguous();
  cv::Mat out(int(m.size(0)), int(m.size(1)), CV_32F);
  std::memcpy(out.data, m.data_ptr<float>(), out.total() * 4);
  return out;
}

double MaxAbsToFixture(const fs::path& pfm, const torch::Tensor& expected) {
  absl::StatusOr<cv::Mat> map = client::ReadPfm(pfm.string());
  EXPECT_TRUE(map.ok()) << pfm << ": " << map.status();
  if (!map.ok()) return 1e9;
  return cv::norm(*map, MapOf(expected), cv::NORM_INF);
}

class NeuralCliTest : public ::testing::Test {
 protected:
  void SetUp() override {
    weights_ = testing::StereoAnywhereFixture("stereoanywhere_seeded.pth");
    vfm_ = testing::StereoAnywhereFixture("depth_anything_v2_vits_seeded.pth");
    const std::string pipeline = testing::StereoAnywhereFixture("pipeline_shared.safetensors");
    if (weights_.empty() || vfm_.empty() || pipeline.empty()) {
      GTEST_SKIP() << "../shared/fixtures/stereoanywhere is absent (a fresh clone): skipped";
    }
    fixture_ = model::ReadSafetensors(pipeline).tensors;
    dir_ = testing::FreshTestDirectory();
    left_ = SavePng(fixture_.at("left_u8"), dir_ / "left.png");
    right_ = SavePng(fixture_.at("right_u8"), dir_ / "right.png");
  }
  void TearDown() override {
    if (!dir_.empty()) fs::remove_all(dir_);
  }

  void ExpectStereoOutputsMatch(const fs::path& out) {
    EXPECT_LE(MaxAbsToFixture(out / "disparity.pfm", fixture_.at("disparity")), 2e-3);
    EXPECT_LE(MaxAbsToFixture(out / "scaled_mono_left.pfm", fixture_.at("scaled_mono_left")), 2e-3);
    EXPECT_LE(MaxAbsToFixture(out / "scaled_mono_right.pfm", fixture_.at("scaled_mono_right")), 2e-3);
    EXPECT_LE(MaxAbsToFixture(out / "confidence.pfm", fixture_.at("confidence")), 5e-5);
  }

  std::string weights_, vfm_, left_, right_;
  model::NamedTensors fixture_;
  fs::path dir_;
};

TEST_F(NeuralCliTest, StereoWithClientMonoMapsMatchesTheFixture) {
  RunningServer server = StartServer({"--stereo_weights=" + weights_});
  ASSERT_FALSE(server.address.empty());
  ASSERT_TRUE(client::WritePfm((dir_ / "ml.pfm").string(), MapOf(fixture_.at("mono_left"))).ok());
  ASSERT_TRUE(client::WritePfm((dir_ / "mr.pfm").string(), MapOf(fixture_.at("mono_right"))).ok());
  std::string output;
  ASSERT_EQ(RunDepthctl({"stereo", "--server=" + server.address, "--left=" + left_,
                         "--right=" + right_, "--mono_left=" + (dir_ / "ml.pfm").string(),
                         "--mono_right=" + (dir_ / "mr.pfm").string(), "--iters=8",
                         "--out_dir=" + (dir_ / "out").string()},
                        &output),
            0)
      << output;
  ExpectStereoOutputsMatch(dir_ / "out");
  EXPECT_TRUE(fs::exists(dir_ / "out" / "disparity.png"));
  EXPECT_TRUE(fs::exists(dir_ / "out" / "disparity_color.png"));
}

TEST_F(NeuralCliTest, FullPipelineFromImagesMatchesTheFixture) {
  RunningServer server =
      StartServer({"--stereo_weights=" + weights_, "--vfm_weights=" + vfm_, "--vfm_input_size=266"});
  ASSERT_FALSE(server.address.empty());
  std::string output;
  ASSERT_EQ(RunDepthctl({"stereo", "--server=" + server.address, "--left=" + left_,
                         "--right=" + right_, "--iters=8", "--out_dir=" + (dir_ / "out").string()},
                        &output),
            0)
      << output;
  ExpectStereoOutputsMatch(dir_ / "out");
  EXPECT_LE(MaxAbsToFixture(dir_ / "out" / "mono_left.pfm", fixture_.at("mono_left")), 1e-4);
  EXPECT_LE(MaxAbsToFixture(dir_ / "out" / "mono_right.pfm", fixture_.at("mono_right")), 1e-4);
}

TEST(CliEndToEndTest, TorchScriptVfmMonoMatchesTheFixture) {
  DEPTH_REQUIRE_FIXTURE(script, "tiny_vfm.torchscript.pt");
  DEPTH_REQUIRE_FIXTURE(expected_path, "tiny_vfm_expected.safetensors");
  const model::NamedTensors expected = model::ReadSafetensors(expected_path).tensors;
  const fs::path dir = testing::FreshTestDirectory();
  const std::string image = SavePng(expected.at("left_u8"), dir / "left.png");
  RunningServer server = StartServer({"--vfm_torchscript=" + script});
  ASSERT_FALSE(server.address.empty());
  std::string output;
  ASSERT_EQ(RunDepthctl({"mono", "--server=" + server.address, "--image=" + image,
                         "--out_dir=" + (dir / "out").string()},
                        &output),
            0)
      << output;
  EXPECT_LE(MaxAbsToFixture(dir / "out" / "mono.pfm", expected.at("normalized_per_image")[0]), 1e-4);
  fs::remove_all(dir);
}

TEST(CliEndToEndTest, StreamPanningAcrossAloeWritesEveryFrameInOrder) {
  testing::AloePair aloe;
  if (!testing::LoadAloe(&aloe)) GTEST_SKIP() << "opencv-doc's Aloe pair is not installed";
  const fs::path dir = testing::FreshTestDirectory();
  fs::create_directories(dir / "left");
  fs::create_directories(dir / "right");
  // 20 frames: a 320x240 window (from the half-size pair) panning right.
  cv::Mat left, right;
  cv::resize(aloe.left_rgb, left, cv::Size(), 0.5, 0.5, cv::INTER_AREA);
  cv::resize(aloe.right_rgb, right, cv::Size(), 0.5, 0.5, cv::INTER_AREA);
  for (int i = 0; i < 20; ++i) {
    const cv::Rect window(i * 15, 150, 320, 240);
    for (auto [view, name] : {std::pair{&left, "left"}, std::pair{&right, "right"}}) {
      cv::Mat bgr;
      cv::cvtColor((*view)(window), bgr, cv::COLOR_RGB2BGR);
      ASSERT_TRUE(cv::imwrite((dir / name / absl::StrCat("frame", 100 + i, ".png")).string(), bgr));
    }
  }
  RunningServer server = StartServer({});
  ASSERT_FALSE(server.address.empty());
  std::string output;
  ASSERT_EQ(RunDepthctl({"stream", "--server=" + server.address,
                         "--left_glob=" + (dir / "left" / "*.png").string(),
                         "--right_glob=" + (dir / "right" / "*.png").string(),
                         "--out_dir=" + (dir / "out").string()},
                        &output),
            0)
      << output;
  for (int i = 0; i < 20; ++i) {
    const fs::path frame = dir / "out" / absl::StrFormat("%06d", i) / "disparity.pfm";
    absl::StatusOr<cv::Mat> d = client::ReadPfm(frame.string());
    ASSERT_TRUE(d.ok()) << frame;
    EXPECT_EQ(d->size(), cv::Size(320, 240));
  }
  EXPECT_FALSE(fs::exists(dir / "out" / "000020"));
  EXPECT_NE(output.find("frames=20"), std::string::npos) << output;
  fs::remove_all(dir);
}

}  // namespace
}  // namespace depth
