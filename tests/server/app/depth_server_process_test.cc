// The depth_server binary as a process: flags, start-up line, SIGTERM drain.
#include <gtest/gtest.h>

#include <grpcpp/grpcpp.h>

#include <string>
#include <thread>
#include <utility>
#include <vector>

#include "depth/v1/depth_service.grpc.pb.h"
#include "grpc/health/v1/health.grpc.pb.h"
#include "tests/support/aloe.h"
#include "tests/support/depth_server_ports.h"
#include "tests/support/fixtures.h"
#include "tests/support/http_exchange.h"
#include "tests/support/subprocess.h"

namespace depth::server {
namespace {

using testing::Subprocess;

void SetEncodedFile(const cv::Mat& rgb, depth::v1::Image* image) {
  cv::Mat bgr;
  cv::cvtColor(rgb, bgr, cv::COLOR_RGB2BGR);
  std::vector<unsigned char> png;
  ASSERT_TRUE(cv::imencode(".png", bgr, png));
  image->set_format(depth::v1::PIXEL_FORMAT_ENCODED);
  image->set_data(png.data(), png.size());
}

TEST(DepthServerProcessTest, SigtermDrainsAcceptedCallsAndExitsZero) {
  testing::AloePair aloe;
  if (!testing::LoadAloe(&aloe)) GTEST_SKIP() << "opencv-doc's Aloe pair is not installed";
  Subprocess server({testing::BuiltBinary("depth_server"), "--host=127.0.0.1", "--port=0",
                     "--metrics_port=-1", "--drain_timeout_s=60"});
  ASSERT_TRUE(server.started());
  const std::optional<testing::ServerPorts> ports =
      testing::WaitForServerPorts(server, std::chrono::seconds(60));
  ASSERT_TRUE(ports.has_value()) << server.output();
  const int grpc_port = ports->grpc, metrics_port = ports->metrics;
  grpc::ChannelArguments args;
  args.SetMaxReceiveMessageSize(64 << 20);  // a float 1282x1110 map is 5.7 MB
  auto channel = grpc::CreateCustomChannel("127.0.0.1:" + std::to_string(grpc_port),
                                           grpc::InsecureChannelCredentials(), args);
  auto stub = depth::v1::DepthService::NewStub(channel);

  // Full-size Aloe takes SGBM a second or more: long enough to signal mid-call.
  depth::v1::StereoRequest request;
  SetEncodedFile(aloe.left_rgb, request.mutable_left());
  SetEncodedFile(aloe.right_rgb, request.mutable_right());
  std::vector<grpc::Status> statuses(3);
  std::vector<depth::v1::StereoResponse> responses(3);
  std::vector<std::thread> callers;
  for (int i = 0; i < 3; ++i) {
    callers.emplace_back([&, i] {
      grpc::ClientContext context;
      statuses[i] = stub->EstimateStereo(&context, request, &responses[i]);
    });
  }
  // SIGTERM once the service holds all three (SGBM needs seconds for them):
  // a call that reached it only after the signal would rightly be refused.
  const std::string all_accepted = "depth_inflight_requests{rpc=\"EstimateStereo\"} 3";
  const absl::Time give_up = absl::Now() + absl::Seconds(60);
  while (testing::HttpGet(metrics_port, "/metrics").find(all_accepted) ==
             std::string::npos &&
         absl::Now() < give_up) {
    absl::SleepFor(absl::Milliseconds(20));
  }
  server.Signal(SIGTERM);
  for (std::thread& t : callers) t.join();
  EXPECT_EQ(server.Wait(), 0) << server.output();
  for (int i = 0; i < 3; ++i) {
    EXPECT_TRUE(statuses[i].ok()) << i << ": " << statuses[i].error_message();
    EXPECT_EQ(responses[i].disparity().width(), 1282u);
  }
  EXPECT_NE(server.output().find("draining"), std::string::npos);
}

TEST(DepthServerProcessTest, BadFlagsFailWithAClearMessage) {
  Subprocess server({testing::BuiltBinary("depth_server"), "--port=0", "--metrics_port=0",
                     "--stereo_engine=nonsense"});
  ASSERT_TRUE(server.started());
  EXPECT_EQ(server.Wait(), 1);
  EXPECT_NE(server.output().find("--stereo_engine: unknown engine 'nonsense' "
                                 "(auto, sgbm, stereoanywhere)"),
            std::string::npos)
      << server.output();

  // Typed flags: refused while the flags are parsed, naming the flag and the
  // accepted values.
  const std::pair<const char*, const char*> typed[] = {
      {"--device=tpu", "--device: 'tpu' is not cpu, cuda or cuda:N"},
      {"--device=cuda:x", "--device: 'cuda:x' is not cpu, cuda or cuda:N"},
      {"--precision=fp64", "--precision: unknown precision 'fp64' (expected fp32, bf16 or fp16)"},
  };
  for (const auto& [flag, message] : typed) {
    Subprocess bad({testing::BuiltBinary("depth_server"), "--port=0", "--metrics_port=0", flag});
    ASSERT_TRUE(bad.started());
    EXPECT_EQ(bad.Wait(), 1) << flag;
    EXPECT_NE(bad.output().find(message), std::string::npos) << bad.output();
  }

  Subprocess missing({testing::BuiltBinary("depth_server"), "--port=0", "--metrics_port=0",
                      "--stereo_weights=/no/such/file.pth"});
  EXPECT_EQ(missing.Wait(), 1);
  EXPECT_NE(missing.output().find("/no/such/file.pth"), std::string::npos) << missing.output();
}

}  // namespace
}  // namespace depth::server
