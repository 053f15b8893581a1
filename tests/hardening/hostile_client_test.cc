// Hostile clients (issue 26): inputs that cost the server far more than they
// cost the sender, and values that cannot work, refused where they enter.
#include <gtest/gtest.h>
#include <signal.h>

#include <chrono>
#include <future>
#include <string>
#include <vector>

#include "absl/time/clock.h"
#include "tests/hardening/hardening_server.h"
#include "tests/support/fixtures.h"
#include "tests/support/jpeg_scan_bomb.h"
#include "tests/support/subprocess.h"

namespace depth::testing {
namespace {

using depth::v1::StereoRequest;
using depth::v1::StereoResponse;

// Two 4096x4096 progressive JPEGs with 3,000 repeated scans each (about 150
// KB; seconds of CPU each if decoded) take both decode threads with a 1 s
// deadline; a normal call sent beside them is still answered within 2 s, and
// the bombs are refused naming the limit and their scan count.
TEST(HostileClientTest, NormalCallBesideTwoScanBombsAnswersWithinTwoSeconds) {
  server::DepthServerOptions options = SgbmServerOptions();
  options.executor.threads = 2;
  InProcessServer server(std::move(options));
  ASSERT_TRUE(server.ok());

  const std::string bomb = JpegScanBomb(cv::Mat(4096, 4096, CV_8UC1, cv::Scalar(128)), 3000);
  ASSERT_FALSE(bomb.empty());
  ASSERT_LT(bomb.size(), 1u << 20);
  StereoRequest bomb_request;
  SetEncoded(bomb, bomb_request.mutable_left());
  SetEncoded(bomb, bomb_request.mutable_right());

  std::vector<std::future<grpc::Status>> bombs;
  for (int i = 0; i < 2; ++i) {
    bombs.push_back(std::async(std::launch::async, [&] {
      StereoResponse response;
      return server.Stereo(bomb_request, &response, absl::Seconds(1));
    }));
  }
  const StereoRequest normal = RawPair(160, 120, 3);
  StereoResponse response;
  const absl::Time start = absl::Now();
  const grpc::Status s = server.Stereo(normal, &response, absl::Seconds(30));
  const absl::Duration took = absl::Now() - start;
  EXPECT_TRUE(s.ok()) << s.error_message();
  EXPECT_LT(took, absl::Seconds(2));
  for (auto& b : bombs) {
    const grpc::Status refused = b.get();
    EXPECT_EQ(refused.error_code(), grpc::StatusCode::INVALID_ARGUMENT) << refused.error_message();
    EXPECT_NE(refused.error_message().find("scans exceeds max_jpeg_scans 64"), std::string::npos)
        << refused.error_message();
  }
  EXPECT_TRUE(server.Serving());
}

// The process's own start: flag values gRPC or the decoder cannot hold are
// refused naming the flag and the largest value, and the server exits 1.
TEST(HostileClientProcessTest, ValuesBeyondWhatTheServerHoldsAreRefusedAtStart) {
  const struct {
    std::string flag;
    std::string expected;
  } cases[] = {
      {"--max_message_bytes=4294967296",
       "--max_message_bytes must be between 1 and 2147483647"},
      {"--max_message_bytes=2147483648",
       "--max_message_bytes must be between 1 and 2147483647"},
      {"--max_pixels=1073741824", "--max_pixels must be between 1 and 536870912"},
  };
  for (const auto& c : cases) {
    Subprocess server({BuiltBinary("depth_server"), "--host=127.0.0.1", "--port=0",
                       "--metrics_port=0", "--stereo_engine=sgbm", c.flag});
    ASSERT_TRUE(server.started());
    // A server that wrongly starts is killed rather than waited for.
    const bool refused =
        server.WaitForLine("depth_server: |listening on port", std::chrono::seconds(60)) &&
        server.output().find(c.expected) != std::string::npos;
    if (!refused) server.Signal(SIGKILL);
    EXPECT_TRUE(refused) << c.flag << ": " << server.output();
    EXPECT_EQ(server.Wait(), 1) << c.flag;
  }
}

}  // namespace
}  // namespace depth::testing
