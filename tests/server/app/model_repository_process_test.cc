// A depth_server process over a model repository of two sets: the embedded
// SGBM engine as `fast`, Stereo Anywhere on the seeded checkpoint with the
// tiny TorchScript VFM as `sa`. Each answers by name; other weights renamed
// onto sa's checkpoint switch the answering version under 4 concurrent calls
// with none failing; a corrupted checkpoint keeps the version serving and
// shows last_error; an unknown model is NOT_FOUND.
#include <gtest/gtest.h>

#include <grpcpp/grpcpp.h>

#include <atomic>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <sstream>
#include <thread>
#include <vector>

#include <opencv2/core.hpp>

#include "absl/time/clock.h"
#include "depth/v1/depth_service.grpc.pb.h"
#include "model/checkpoint/zip_archive.h"
#include "model/checkpoint/zip_writer.h"
#include "tests/support/depth_server_ports.h"
#include "tests/support/fixtures.h"
#include "tests/support/subprocess.h"
#include "tests/support/test_directory.h"

namespace depth::server {
namespace {

namespace fs = std::filesystem;
using testing::Subprocess;

std::string ReadAll(const fs::path& path) {
  std::ifstream in(path, std::ios::binary);
  std::stringstream bytes;
  bytes << in.rdbuf();
  return bytes.str();
}

void WriteAll(const fs::path& path, const std::string& bytes) {
  std::ofstream(path, std::ios::binary) << bytes;
}

// Other weights of the same network: every float storage of the checkpoint
// scaled by 1.05 (8-byte records, int64 counters, kept).
std::string OtherWeights(const std::string& checkpoint) {
  model::ZipArchive archive(checkpoint);
  std::vector<model::ZipWriterEntry> entries;
  for (const std::string& name : archive.Names()) {
    std::string data(*archive.Find(name));
    if (name.find("/data/") != std::string::npos && data.size() > 8 && data.size() % 4 == 0) {
      for (size_t i = 0; i < data.size(); i += 4) {
        float value;
        std::memcpy(&value, data.data() + i, 4);
        value *= 1.05f;
        std::memcpy(data.data() + i, &value, 4);
      }
    }
    entries.push_back({name, std::move(data)});
  }
  return model::WriteZip(entries);
}

// Replaces `path` atomically, as the README asks.
void RenameOnto(const fs::path& path, const std::string& bytes) {
  const fs::path tmp = path.parent_path() / ".incoming";
  WriteAll(tmp, bytes);
  fs::rename(tmp, path);
}

depth::v1::StereoRequest Pair(const std::string& model) {
  cv::Mat left(64, 128, CV_8UC3);
  cv::randu(left, 0, 255);
  cv::Mat right(64, 128, CV_8UC3);
  // The right view: the left shifted by 4 pixels.
  right.setTo(0);
  left.colRange(4, 128).copyTo(right.colRange(0, 124));
  depth::v1::StereoRequest request;
  for (auto [mat, image] : {std::pair{&left, request.mutable_left()},
                            std::pair{&right, request.mutable_right()}}) {
    image->set_format(depth::v1::PIXEL_FORMAT_RGB8);
    image->set_width(uint32_t(mat->cols));
    image->set_height(uint32_t(mat->rows));
    image->set_data(mat->data, mat->total() * mat->elemSize());
  }
  request.mutable_options()->set_iterations(2);
  request.set_model(model);
  return request;
}

depth::v1::ModelStatus StatusOf(depth::v1::DepthService::Stub& stub, const std::string& name) {
  grpc::ClientContext context;
  depth::v1::ServerInfo info;
  stub.GetServerInfo(&context, {}, &info);
  for (const depth::v1::ModelStatus& model : info.models()) {
    if (model.name() == name) return model;
  }
  return {};
}

TEST(ModelRepositoryProcessTest, ModelsAnswerByNameAndSwapWithoutAFailedCall) {
  DEPTH_REQUIRE_FIXTURE(seeded, "stereoanywhere_seeded.pth");
  DEPTH_REQUIRE_FIXTURE(tiny_vfm, "tiny_vfm.torchscript.pt");
  const fs::path root = testing::FreshTestDirectory();
  fs::create_directories(root / "fast");
  fs::create_directories(root / "sa");
  WriteAll(root / "fast" / "model.pbtxt", "engine: \"sgbm\"\nmax_disparity: 32\n");
  WriteAll(root / "sa" / "model.pbtxt",
           "engine: \"stereoanywhere\"\nstereo_weights: \"stereo.pth\"\nvfm_weights: \"" +
               tiny_vfm + "\"\n");
  const std::string original = ReadAll(seeded);
  WriteAll(root / "sa" / "stereo.pth", original);

  Subprocess server({testing::BuiltBinary("depth_server"), "--host=127.0.0.1", "--port=0",
                     "--metrics_port=0", "--model_repository=" + root.string(),
                     "--default_model=fast", "--model_poll_s=1", "--max_memory_mb=0"});
  ASSERT_TRUE(server.started());
  const std::optional<testing::ServerPorts> ports =
      testing::WaitForServerPorts(server, std::chrono::seconds(300));
  ASSERT_TRUE(ports.has_value()) << server.output();
  auto stub = depth::v1::DepthService::NewStub(grpc::CreateChannel(
      "127.0.0.1:" + std::to_string(ports->grpc), grpc::InsecureChannelCredentials()));

  const auto call = [&](const std::string& model, depth::v1::StereoResponse* response) {
    grpc::ClientContext context;
    context.set_deadline(std::chrono::system_clock::now() + std::chrono::seconds(120));
    return stub->EstimateStereo(&context, Pair(model), response);
  };
  depth::v1::StereoResponse fast, by_default, sa;
  ASSERT_TRUE(call("fast", &fast).ok());
  ASSERT_TRUE(call("", &by_default).ok());
  ASSERT_TRUE(call("sa", &sa).ok());
  EXPECT_EQ(fast.stereo_model().name(), "fast");
  EXPECT_EQ(fast.stereo_model().engine(), "sgbm");
  EXPECT_EQ(by_default.stereo_model().name(), "fast");
  EXPECT_EQ(sa.stereo_model().name(), "sa");
  EXPECT_EQ(sa.stereo_model().engine(), "stereoanywhere");
  EXPECT_EQ(sa.vfm_model().version(), sa.stereo_model().version());
  const std::string first_version = sa.stereo_model().version();
  ASSERT_FALSE(first_version.empty());

  depth::v1::StereoResponse unknown;
  const grpc::Status not_found = call("huge", &unknown);
  EXPECT_EQ(not_found.error_code(), grpc::StatusCode::NOT_FOUND);
  EXPECT_NE(not_found.error_message().find("fast, sa"), std::string::npos)
      << not_found.error_message();

  // Other weights under 4 concurrent callers: every call succeeds, and the
  // answering version switches.
  std::atomic<bool> stop{false};
  std::atomic<int> failed{0};
  std::atomic<bool> switched{false};
  std::string new_disparity;
  absl::Mutex mu;
  std::vector<std::thread> callers;
  for (int i = 0; i < 4; ++i) {
    callers.emplace_back([&] {
      while (!stop.load()) {
        depth::v1::StereoResponse response;
        const grpc::Status status = call("sa", &response);
        if (!status.ok()) {
          ++failed;
          ADD_FAILURE() << status.error_message();
        } else if (response.stereo_model().version() != first_version) {
          absl::MutexLock lock(&mu);
          new_disparity = response.disparity().data();
          switched = true;
        }
      }
    });
  }
  const absl::Time renamed = absl::Now();
  RenameOnto(root / "sa" / "stereo.pth", OtherWeights(original));
  while (!switched.load() && absl::Now() < renamed + absl::Seconds(240)) {
    absl::SleepFor(absl::Milliseconds(50));
  }
  const absl::Duration switch_time = absl::Now() - renamed;
  stop = true;
  for (std::thread& t : callers) t.join();
  ASSERT_TRUE(switched.load()) << server.output();
  EXPECT_EQ(failed.load(), 0);
  EXPECT_NE(new_disparity, sa.disparity().data()) << "other weights, same disparity";
  std::printf("swap_s=%.2f\n", absl::ToDoubleSeconds(switch_time));
  const depth::v1::ModelStatus swapped = StatusOf(*stub, "sa");
  EXPECT_EQ(swapped.state(), depth::v1::MODEL_STATE_READY);
  const std::string second_version = swapped.version();
  EXPECT_NE(second_version, first_version);

  // A corrupted checkpoint: the version serving stays, last_error says why.
  std::string corrupted = original.substr(0, original.size() / 2);
  RenameOnto(root / "sa" / "stereo.pth", corrupted);
  depth::v1::ModelStatus status;
  const absl::Time give_up = absl::Now() + absl::Seconds(60);
  while ((status = StatusOf(*stub, "sa")).last_error().empty() && absl::Now() < give_up) {
    absl::SleepFor(absl::Milliseconds(100));
  }
  EXPECT_NE(status.last_error(), "") << server.output();
  EXPECT_EQ(status.version(), second_version);
  EXPECT_EQ(status.state(), depth::v1::MODEL_STATE_READY);
  depth::v1::StereoResponse after;
  ASSERT_TRUE(call("sa", &after).ok());
  EXPECT_EQ(after.stereo_model().version(), second_version);

  server.Signal(SIGTERM);
  EXPECT_EQ(server.Wait(), 0) << server.output();
  EXPECT_NE(server.output().find("failed to load"), std::string::npos);
}

}  // namespace
}  // namespace depth::server
