// Hostile clients (issue 26): inputs that cost the server far more than they
// cost the sender, and values that cannot work, refused where they enter.
#include <gtest/gtest.h>
#include <signal.h>

#include <atomic>
#include <chrono>
#include <future>
#include <string>
#include <thread>
#include <vector>

#include "absl/time/clock.h"
#include "tests/hardening/hardening_server.h"
#include "tests/support/fixtures.h"
#include "tests/support/http_exchange.h"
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

// Freed memory goes back once the server is idle: the server's
// return_memory runs after the idle time that follows a call, once, and not
// while a call is in flight.
TEST(MemoryTest, FreedMemoryIsReturnedOnceIdleAfterWork) {
  std::atomic<int> returned{0};
  server::DepthServerOptions options = SgbmServerOptions();
  options.return_memory_after_idle = absl::Milliseconds(300);
  options.return_memory = [&returned] { ++returned; };
  InProcessServer server(std::move(options));
  ASSERT_TRUE(server.ok());
  StereoResponse response;
  ASSERT_TRUE(server.Stereo(RawPair(160, 120, 1), &response).ok());
  // Warm-up bypasses the service: only the call counts as work.
  EXPECT_EQ(returned, 0);
  for (int i = 0; i < 500 && returned == 0; ++i) absl::SleepFor(absl::Milliseconds(10));
  EXPECT_EQ(returned, 1);
  absl::SleepFor(absl::Milliseconds(600));
  EXPECT_EQ(returned, 1);
  ASSERT_TRUE(server.Stereo(RawPair(160, 120, 2), &response).ok());
  for (int i = 0; i < 500 && returned == 1; ++i) absl::SleepFor(absl::Milliseconds(10));
  EXPECT_EQ(returned, 2);
}

std::shared_ptr<grpc::Channel> OwnConnection(int port) {
  grpc::ChannelArguments args;
  // Its own connection, not one shared with other channels to the server.
  args.SetInt(GRPC_ARG_USE_LOCAL_SUBCHANNEL_POOL, 1);
  return grpc::CreateCustomChannel(absl::StrCat("127.0.0.1:", port),
                                   grpc::InsecureChannelCredentials(), args);
}

grpc::Status Info(grpc::Channel& channel, absl::Duration timeout) {
  auto stub = depth::v1::DepthService::NewStub(
      std::shared_ptr<grpc::Channel>(&channel, [](grpc::Channel*) {}));
  grpc::ClientContext context;
  context.set_deadline(absl::ToChronoTime(absl::Now() + timeout));
  depth::v1::ServerInfo info;
  return stub->GetServerInfo(&context, {}, &info);
}

// --max_concurrent_streams: an idle stream holds its connection's one slot,
// so a call on that connection waits (here past its deadline) while other
// connections are served; closing the stream frees the slot.
TEST(TransportLimitsTest, ConcurrentStreamsPerConnectionAreBounded) {
  server::DepthServerOptions options = SgbmServerOptions();
  options.transport.max_concurrent_streams = 1;
  InProcessServer server(std::move(options));
  ASSERT_TRUE(server.ok());
  std::shared_ptr<grpc::Channel> held = OwnConnection(server.server().port());
  ASSERT_TRUE(Info(*held, absl::Seconds(10)).ok());

  auto stub = depth::v1::DepthService::NewStub(held);
  grpc::ClientContext stream_context;
  stream_context.set_deadline(absl::ToChronoTime(absl::Now() + absl::Seconds(60)));
  auto stream = stub->StreamStereo(&stream_context);
  EXPECT_EQ(Info(*held, absl::Seconds(1)).error_code(), grpc::StatusCode::DEADLINE_EXCEEDED);
  EXPECT_TRUE(Info(*OwnConnection(server.server().port()), absl::Seconds(10)).ok());
  stream->WritesDone();
  StereoResponse ignored;
  while (stream->Read(&ignored)) {
  }
  EXPECT_TRUE(stream->Finish().ok());
  EXPECT_TRUE(Info(*held, absl::Seconds(10)).ok());
}

// --max_connection_idle_s: a connection with no call open is closed by the
// server (the channel falls back to IDLE), so idle clients hold nothing.
TEST(TransportLimitsTest, IdleConnectionsAreClosed) {
  server::DepthServerOptions options = SgbmServerOptions();
  options.transport.max_connection_idle_s = 1;
  InProcessServer server(std::move(options));
  ASSERT_TRUE(server.ok());
  std::shared_ptr<grpc::Channel> channel = OwnConnection(server.server().port());
  ASSERT_TRUE(Info(*channel, absl::Seconds(10)).ok());
  ASSERT_EQ(channel->GetState(false), GRPC_CHANNEL_READY);
  const auto give_up = std::chrono::system_clock::now() + std::chrono::seconds(20);
  while (channel->GetState(false) == GRPC_CHANNEL_READY &&
         channel->WaitForStateChange(GRPC_CHANNEL_READY, give_up)) {
  }
  EXPECT_NE(channel->GetState(false), GRPC_CHANNEL_READY);
}

TEST(TransportLimitsTest, AQuotaThatCannotHoldOneMessageIsRefused) {
  server::DepthServerOptions options = SgbmServerOptions();
  options.host = "127.0.0.1";
  options.port = 0;
  options.metrics_port = 0;
  options.transport.memory_mb = 16;
  const absl::Status s = server::DepthServer::Start(std::move(options)).status();
  EXPECT_EQ(s.code(), absl::StatusCode::kInvalidArgument);
  EXPECT_NE(s.message().find("--grpc_memory_mb must be 0 (no quota) or hold one "
                             "--max_message_bytes (64 MiB)"),
            std::string::npos)
      << s;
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
      {"--max_connection_age_s=-1", "--max_connection_age_s must be between 0 and 2147483"},
  };
  for (const auto& c : cases) {
    Subprocess server({BuiltBinary("depth_server"), "--host=127.0.0.1", "--port=0",
                       "--metrics_port=0", "--stereo_engine=sgbm", c.flag});
    ASSERT_TRUE(server.started());
    // A server that wrongly starts is killed rather than waited for. Other
    // lines may come first (a sanitizer build warns about the allocator).
    const bool refused =
        server.WaitForLine(c.expected + "|listening on port", std::chrono::seconds(60)) &&
        server.output().find(c.expected) != std::string::npos;
    if (!refused) server.Signal(SIGKILL);
    EXPECT_TRUE(refused) << c.flag << ": " << server.output();
    EXPECT_EQ(server.Wait(), 1) << c.flag;
  }
}

// /metrics against clients that hold connections (one dripping a request a
// byte a second, one sending without end after its request): six scrapes a
// second apart are answered, and SIGTERM with both connected exits within the
// drain timeout.
TEST(HostileClientProcessTest, MetricsServeBesideHeldConnectionsAndStopWithinTheDrain) {
  Subprocess server({BuiltBinary("depth_server"), "--host=127.0.0.1", "--port=0",
                     "--metrics_port=-1", "--stereo_engine=sgbm", "--drain_timeout_s=3"});
  ASSERT_TRUE(server.started());
  const auto port = server.WaitForLine("metrics port ([0-9]+)", std::chrono::seconds(60));
  ASSERT_TRUE(port.has_value()) << server.output();
  const int metrics_port = std::stoi(*port);
  DrippingClient dripping(metrics_port, std::chrono::seconds(1));
  DrippingClient after_request(metrics_port, std::chrono::milliseconds(100), true);
  int answered = 0;
  for (int i = 0; i < 6; ++i) {
    std::this_thread::sleep_for(std::chrono::seconds(1));
    const std::string scrape = HttpExchange(metrics_port, {"GET /metrics HTTP/1.1\r\n\r\n"},
                                            {}, std::chrono::seconds(3));
    answered += scrape.find("depth_inflight_streams") != std::string::npos;
  }
  EXPECT_GE(answered, 5);
  const auto start = std::chrono::steady_clock::now();
  server.Signal(SIGTERM);
  EXPECT_EQ(server.Wait(), 0) << server.output();
  EXPECT_LT(std::chrono::steady_clock::now() - start, std::chrono::seconds(3)) << server.output();
}

}  // namespace
}  // namespace depth::testing
