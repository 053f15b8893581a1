// Hostile clients (issue 26): inputs that cost the server far more than they
// cost the sender, and values that cannot work, refused where they enter.
#include <gtest/gtest.h>
#include <signal.h>

#include <algorithm>
#include <atomic>
#include <chrono>
#include <cstdio>
#include <fstream>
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

using grpc::health::v1::HealthCheckResponse;

// --max_open_calls: streams (health Watch included) hold the server-wide
// slots, beyond them StreamStereo, unary calls and Watch are refused with
// RESOURCE_EXHAUSTED naming the limit, health Check still answers, and a
// closed stream frees its slot. Watch streams end at shutdown.
TEST(TransportLimitsTest, OpenCallsAreCappedServerWideHealthWatchIncluded) {
  server::DepthServerOptions options = SgbmServerOptions();
  options.transport.max_open_calls = 2;
  InProcessServer server(std::move(options));
  ASSERT_TRUE(server.ok());
  const int port = server.server().port();
  auto health = grpc::health::v1::Health::NewStub(OwnConnection(port));
  grpc::ClientContext watch_context;
  auto watch = health->Watch(&watch_context, {});
  HealthCheckResponse status;
  ASSERT_TRUE(watch->Read(&status));
  EXPECT_EQ(status.status(), HealthCheckResponse::SERVING);

  auto stub = depth::v1::DepthService::NewStub(OwnConnection(port));
  grpc::ClientContext held_context;
  auto held = stub->StreamStereo(&held_context);
  // The stream is open on the server once its metrics say so.
  for (int i = 0; i < 500 && server.Metric("depth_inflight_streams") < 1; ++i) {
    absl::SleepFor(absl::Milliseconds(10));
  }
  ASSERT_EQ(server.Metric("depth_inflight_streams"), 1);
  // Two open (the watch and the stream): the third of each kind is refused.
  grpc::ClientContext refused_context;
  auto refused = stub->StreamStereo(&refused_context);
  StereoResponse ignored;
  EXPECT_FALSE(refused->Read(&ignored));
  const grpc::Status refused_status = refused->Finish();
  EXPECT_EQ(refused_status.error_code(), grpc::StatusCode::RESOURCE_EXHAUSTED);
  EXPECT_NE(refused_status.error_message().find("--max_open_calls=2"), std::string::npos)
      << refused_status.error_message();
  StereoResponse response;
  EXPECT_EQ(server.Stereo(RawPair(32, 24, 1), &response).error_code(),
            grpc::StatusCode::RESOURCE_EXHAUSTED);
  grpc::ClientContext second_watch_context;
  auto second_watch = health->Watch(&second_watch_context, {});
  EXPECT_FALSE(second_watch->Read(&status));
  EXPECT_EQ(second_watch->Finish().error_code(), grpc::StatusCode::RESOURCE_EXHAUSTED);
  EXPECT_TRUE(server.Serving());

  held->WritesDone();
  while (held->Read(&ignored)) {
  }
  EXPECT_TRUE(held->Finish().ok());
  bool answered = false;
  for (int i = 0; i < 200 && !answered; ++i) {
    answered = server.Stereo(RawPair(32, 24, 1), &response).ok();
    if (!answered) absl::SleepFor(absl::Milliseconds(10));
  }
  EXPECT_TRUE(answered);

  // Shutdown ends the watch (NOT_SERVING first) instead of waiting for it.
  std::thread stop([&] { server.server().Shutdown(absl::Seconds(30)); });
  const absl::Time start = absl::Now();
  while (watch->Read(&status)) EXPECT_EQ(status.status(), HealthCheckResponse::NOT_SERVING);
  watch->Finish();
  stop.join();
  EXPECT_LT(absl::Now() - start, absl::Seconds(5));
}

// --stream_idle_timeout_s: a stream whose client sends nothing is ended with
// DEADLINE_EXCEEDED naming the flag (and frees its slot); one that keeps
// sending frames is not, however long it lasts.
TEST(TransportLimitsTest, IdleStreamsAreEnded) {
  server::DepthServerOptions options = SgbmServerOptions();
  options.service.stream_idle_timeout = absl::Milliseconds(400);
  options.transport.max_open_calls = 2;
  InProcessServer server(std::move(options));
  ASSERT_TRUE(server.ok());
  grpc::ClientContext idle_context;
  idle_context.set_deadline(absl::ToChronoTime(absl::Now() + absl::Seconds(30)));
  auto idle = server.stub()->StreamStereo(&idle_context);
  grpc::ClientContext busy_context;
  busy_context.set_deadline(absl::ToChronoTime(absl::Now() + absl::Seconds(30)));
  auto busy = server.stub()->StreamStereo(&busy_context);
  const absl::Time start = absl::Now();
  StereoResponse response;
  // The busy stream sends a frame every 100 ms for 1.2 s: three idle times.
  for (int i = 0; i < 12; ++i) {
    ASSERT_TRUE(busy->Write(RawPair(32, 24, i)));
    ASSERT_TRUE(busy->Read(&response));
    absl::SleepFor(absl::Milliseconds(100));
  }
  EXPECT_FALSE(idle->Read(&response));
  const grpc::Status ended = idle->Finish();
  EXPECT_LT(absl::Now() - start, absl::Seconds(10));
  EXPECT_EQ(ended.error_code(), grpc::StatusCode::DEADLINE_EXCEEDED) << ended.error_message();
  EXPECT_NE(ended.error_message().find("--stream_idle_timeout_s"), std::string::npos)
      << ended.error_message();
  // Its slot is free again: a unary call fits beside the busy stream.
  EXPECT_TRUE(server.Stereo(RawPair(32, 24, 1), &response).ok());
  busy->WritesDone();
  while (busy->Read(&response)) {
  }
  EXPECT_TRUE(busy->Finish().ok());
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

// The process's resident size in MB (0 when it cannot be read).
double ResidentMb(pid_t pid) {
  std::ifstream status("/proc/" + std::to_string(pid) + "/status");
  std::string line;
  while (std::getline(status, line)) {
    if (line.rfind("VmRSS:", 0) == 0) return std::stod(line.substr(6)) / 1024.0;
  }
  return 0;
}

// 5,000 idle StreamStereo calls on one connection (its per-connection limit
// raised so that one connection carries them all): the server-wide cap
// (--max_open_calls, default 500) holds 500 of them open and refuses the rest,
// the resident size grows by at most 60 MB, and health stays SERVING.
// They open in waves of 500, each once the last has been answered: every call
// the server has set up costs about 20 KB until it is refused (5,000 at once
// uncapped: +100 MB here), so 5,000 HEADERS in one burst can briefly cost
// that much before the first refusal runs, depending on how gRPC's threads
// interleave. A burst is bounded by the connection's max_concurrent_streams
// (100 by default) and the resource quota; what the open-call cap bounds is
// what open streams hold, and that refused calls give their memory back.
TEST(HostileClientProcessTest, FiveThousandIdleStreamsOnOneConnectionAreBounded) {
  Subprocess server({BuiltBinary("depth_server"), "--host=127.0.0.1", "--port=0",
                     "--metrics_port=0", "--stereo_engine=sgbm",
                     "--max_concurrent_streams=5000", "--drain_timeout_s=5"});
  ASSERT_TRUE(server.started());
  const auto port = server.WaitForLine("listening on port ([0-9]+)", std::chrono::seconds(60));
  ASSERT_TRUE(port.has_value()) << server.output();
  std::shared_ptr<grpc::Channel> channel = OwnConnection(std::stoi(*port));
  ASSERT_TRUE(Info(*channel, absl::Seconds(10)).ok());
  const double before_mb = ResidentMb(server.pid());
  ASSERT_GT(before_mb, 0);

  constexpr int kStreams = 5000;
  constexpr int kDefaultOpenCalls = 500;
  constexpr int kWave = 500;
  auto stub = depth::v1::DepthService::NewStub(channel);
  grpc::CompletionQueue queue;
  std::vector<std::unique_ptr<grpc::ClientContext>> contexts;
  std::vector<std::unique_ptr<grpc::ClientAsyncReaderWriter<StereoRequest, StereoResponse>>>
      streams;
  std::vector<grpc::Status> statuses(kStreams);
  int refused = 0, finished = 0, started = 0;
  const auto give_up = std::chrono::system_clock::now() + std::chrono::seconds(120);
  // Tags: 2i started, 2i+1 finished. Takes one event: a started stream asks
  // for its status. The index of a stream that finished, -1 for another
  // event, -2 when none came in time.
  const auto next_finished = [&]() -> int {
    void* tag;
    bool ok;
    if (queue.AsyncNext(&tag, &ok, give_up) != grpc::CompletionQueue::GOT_EVENT) return -2;
    const intptr_t t = reinterpret_cast<intptr_t>(tag);
    if (t % 2 == 0) {
      ++started;
      streams[t / 2]->Finish(&statuses[t / 2], reinterpret_cast<void*>(t + 1));
      return -1;
    }
    ++finished;
    return int(t / 2);
  };
  for (int wave_end = kWave; wave_end <= kStreams; wave_end += kWave) {
    for (int i = int(streams.size()); i < wave_end; ++i) {
      contexts.push_back(std::make_unique<grpc::ClientContext>());
      streams.push_back(stub->PrepareAsyncStreamStereo(contexts.back().get(), &queue));
      streams.back()->StartCall(reinterpret_cast<void*>(intptr_t(2 * i)));
    }
    // Until the wave has started and each refusal due by now has come: the
    // rest are open on the server.
    const int refusals_due = std::max(0, wave_end - kDefaultOpenCalls);
    for (int i; (started < wave_end || refused < refusals_due) && (i = next_finished()) != -2;) {
      if (i < 0) continue;
      EXPECT_EQ(statuses[i].error_code(), grpc::StatusCode::RESOURCE_EXHAUSTED)
          << statuses[i].error_message();
      refused += statuses[i].error_code() == grpc::StatusCode::RESOURCE_EXHAUSTED;
    }
    EXPECT_EQ(refused, refusals_due) << "wave ending at " << wave_end;
    if (refused != refusals_due) break;
  }
  EXPECT_EQ(refused, kStreams - kDefaultOpenCalls);
  // The open ones settle (no event may come for them).
  std::this_thread::sleep_for(std::chrono::seconds(1));
  const double after_mb = ResidentMb(server.pid());
  std::printf("idle streams: rss_before_mb=%.1f rss_after_mb=%.1f refused=%d\n", before_mb,
              after_mb, refused);
#if defined(__SANITIZE_ADDRESS__) || defined(__SANITIZE_THREAD__)
  // The sanitizers' shadow memory and quarantine grow the instrumented
  // server's RSS (158 MB here under ASan): the bound holds for plain builds.
#else
  EXPECT_LE(after_mb - before_mb, 60.0);
#endif
  {
    auto health = grpc::health::v1::Health::NewStub(OwnConnection(std::stoi(*port)));
    grpc::ClientContext context;
    context.set_deadline(absl::ToChronoTime(absl::Now() + absl::Seconds(10)));
    grpc::health::v1::HealthCheckResponse response;
    EXPECT_TRUE(health->Check(&context, {}, &response).ok());
    EXPECT_EQ(response.status(), grpc::health::v1::HealthCheckResponse::SERVING);
  }
  for (auto& context : contexts) context->TryCancel();
  while (finished < kStreams && next_finished() != -2) {
  }
  EXPECT_EQ(finished, kStreams);
  queue.Shutdown();
  void* tag;
  bool ok;
  while (queue.Next(&tag, &ok)) {
  }
  server.Signal(SIGTERM);
  EXPECT_EQ(server.Wait(), 0) << server.output();
}

}  // namespace
}  // namespace depth::testing
