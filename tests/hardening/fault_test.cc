// Faults around the service: clients that cancel or vanish mid-stream,
// deadlines passing in the queue, SIGTERM under load, and an engine that
// throws. Each must fail only what it touches and leave the server serving
// with no stream left open.
#include <gtest/gtest.h>

#include <signal.h>

#include <atomic>
#include <filesystem>
#include <map>
#include <stdexcept>
#include <string>
#include <thread>
#include <vector>

#include <opencv2/imgcodecs.hpp>

#include "absl/synchronization/mutex.h"
#include "tests/hardening/hardening_server.h"
#include "tests/server/fake_engines.h"
#include "tests/support/fixtures.h"
#include "tests/support/subprocess.h"

namespace depth::testing {
namespace {

using depth::v1::StereoRequest;
using depth::v1::StereoResponse;
using server::testing::FakeEngineLog;
using server::testing::FakeStereoEngine;

constexpr char kOpenStreams[] = "depth_inflight_streams";

// Fails its batch by throwing when a pair's left view starts with a white
// pixel; computes like FakeStereoEngine otherwise.
class ThrowingStereoEngine final : public server::StereoEngine {
 public:
  explicit ThrowingStereoEngine(FakeEngineLog* log) : fake_(log) {}
  absl::StatusOr<std::vector<server::StereoOutput>> Run(
      absl::Span<const server::StereoInput* const> batch) override {
    for (const server::StereoInput* input : batch) {
      if (input->left_rgb.at<cv::Vec3b>(0, 0) == cv::Vec3b(255, 255, 255)) {
        throw std::runtime_error("poisoned pair");
      }
    }
    return fake_.Run(batch);
  }

 private:
  FakeStereoEngine fake_;
};

class ThrowingStereoFactory final : public server::StereoEngineFactory {
 public:
  explicit ThrowingStereoFactory(FakeEngineLog* log) : log_(log) {}
  absl::StatusOr<std::unique_ptr<server::StereoEngine>> CreateInstance() override {
    return std::make_unique<ThrowingStereoEngine>(log_);
  }
  server::EngineIdentity Identity() const override { return {"throwing_fake", "test"}; }
  bool NeedsMono() const override { return false; }

 private:
  FakeEngineLog* log_;
};

StereoRequest PoisonedPair() {
  StereoRequest request = RawPair(16, 16, 1, "poison");
  std::string& data = *request.mutable_left()->mutable_data();
  data[0] = data[1] = data[2] = '\xff';
  return request;
}

struct ServerSetup {
  bool throwing = false;
  size_t max_batch_size = 1;
  size_t max_queue = 64;
  // The server's clock: real, or the fixture's fake one.
  bool fake_clock = false;
};

class FaultTest : public ::testing::Test {
 protected:
  // A fake (optionally throwing) stereo engine behind log_.gate.
  void StartServer(const ServerSetup& setup = {}) {
    server::DepthServerOptions options;
    options.build_engines = server::testing::BuildWith([this, setup](const server::EngineContext&) {
      server::PipelineEngines engines;
      if (setup.throwing) {
        engines.stereo = std::make_unique<ThrowingStereoFactory>(&log_);
      } else {
        engines.stereo = std::make_unique<server::testing::FakeStereoFactory>(&log_, false);
      }
      return engines;
    });
    server::BatchingOptions& batching = options.pipeline.stereo_pool.batching;
    batching.max_batch_size = setup.max_batch_size;
    batching.max_queue_delay_us = setup.max_batch_size > 1 ? 50000 : 0;
    batching.max_queue = setup.max_queue;
    if (setup.fake_clock) options.clock = &clock_;
    server_ = std::make_unique<InProcessServer>(std::move(options));
    ASSERT_TRUE(server_->ok());
  }

  // Shuts the server down. gRPC returns from it only once every call's
  // reactor is done (OnDone, where the open-streams gauge drops), so the
  // gauge has settled; a stream that a fault left open would hold it until
  // the drain deadline, where gRPC cancels it, so returning sooner shows that
  // the fault closed the stream itself.
  void ShutDownExpectingNoOpenStream() {
    const absl::Duration drain = absl::Seconds(30);
    const absl::Time start = absl::Now();
    server_->server().Shutdown(drain);
    EXPECT_LT(absl::Now() - start, drain);
    EXPECT_EQ(server_->Metric(kOpenStreams), 0.0);
  }

  FakeEngineLog log_;
  server::FakeClock clock_;
  std::unique_ptr<InProcessServer> server_;
};

// The client cancels after its first answer, while frame 1 is held in the
// worker and frames 2 and 3 wait behind it.
TEST_F(FaultTest, ClientCancellingMidStreamClosesTheStream) {
  StartServer();
  grpc::ClientContext context;
  auto stream = server_->stub()->StreamStereo(&context);
  ASSERT_TRUE(stream->Write(RawPair(24, 16, 0)));
  StereoResponse first;
  ASSERT_TRUE(stream->Read(&first));
  log_.gate.Close();
  for (int i = 1; i < 4; ++i) EXPECT_TRUE(stream->Write(RawPair(24, 16, i)));
  log_.gate.AwaitArrivals(1);
  // The stream opened before its first frame was read and cannot close
  // while a frame is computing.
  EXPECT_EQ(server_->Metric(kOpenStreams), 1.0);
  context.TryCancel();
  StereoResponse r;
  while (stream->Read(&r)) {
  }
  EXPECT_EQ(stream->Finish().error_code(), grpc::StatusCode::CANCELLED);
  log_.gate.Open();
  EXPECT_TRUE(server_->Serving());
  StereoResponse response;
  EXPECT_TRUE(server_->Stereo(RawPair(24, 16, 9), &response).ok());
  ShutDownExpectingNoOpenStream();
}

// depthctl is killed while its first frame is held in the worker and the
// frames it wrote after it wait behind it.
TEST_F(FaultTest, ClientProcessKilledMidStreamClosesTheStream) {
  StartServer();
  log_.gate.Close();
  const std::filesystem::path dir =
      std::filesystem::temp_directory_path() / absl::StrCat("harden_vanish_", getpid());
  for (const char* side : {"left", "right"}) {
    std::filesystem::create_directories(dir / side);
    for (int i = 0; i < 40; ++i) {
      cv::imwrite((dir / side / absl::StrCat(i + 100, ".png")).string(), RandomRgb(24, 16, i));
    }
  }
  Subprocess client({BuiltBinary("depthctl"), "stream",
                     absl::StrCat("--server=127.0.0.1:", server_->server().port()),
                     "--left_glob=" + (dir / "left" / "*.png").string(),
                     "--right_glob=" + (dir / "right" / "*.png").string(),
                     "--out_dir=" + (dir / "out").string()});
  ASSERT_TRUE(client.started());
  log_.gate.AwaitArrivals(1);
  EXPECT_EQ(server_->Metric(kOpenStreams), 1.0) << client.output();
  client.Signal(SIGKILL);
  EXPECT_EQ(client.Wait(), 128 + SIGKILL);
  log_.gate.Open();
  EXPECT_TRUE(server_->Serving());
  ShutDownExpectingNoOpenStream();
  std::filesystem::remove_all(dir);
}

// The gate holds the stream's frames until its deadline has passed, so none
// is answered.
TEST_F(FaultTest, StreamDeadlinePassingWhileFramesQueueEndsTheStream) {
  StartServer();
  log_.gate.Close();
  grpc::ClientContext context;
  context.set_deadline(absl::ToChronoTime(absl::Now() + absl::Milliseconds(100)));
  auto stream = server_->stub()->StreamStereo(&context);
  for (int i = 0; i < 4; ++i) stream->Write(RawPair(24, 16, i));
  StereoResponse r;
  int answered = 0;
  while (stream->Read(&r)) ++answered;
  EXPECT_EQ(stream->Finish().error_code(), grpc::StatusCode::DEADLINE_EXCEEDED);
  EXPECT_EQ(answered, 0);
  log_.gate.Open();
  EXPECT_TRUE(server_->Serving());
  ShutDownExpectingNoOpenStream();
}

// Five late calls race for the four places in the queue behind the held
// worker: once the refused one is answered, four are queued. Their deadlines
// then pass on the server's (fake) clock, which gRPC's deadline is read on.
TEST_F(FaultTest, UnaryDeadlinePassingInTheQueueIsNeverComputed) {
  constexpr int kQueued = 4;
  ServerSetup setup;
  setup.max_queue = kQueued;
  setup.fake_clock = true;
  StartServer(setup);
  const int items_before = log_.items.load();
  log_.gate.Close();
  std::thread busy([&] {
    StereoResponse r;
    EXPECT_TRUE(server_->Stereo(RawPair(16, 16, 1), &r).ok());
  });
  log_.gate.AwaitArrivals(1);
  absl::Mutex mu;
  std::vector<grpc::Status> answers;  // in the order they come
  std::vector<std::thread> late;
  for (int i = 0; i <= kQueued; ++i) {
    late.emplace_back([&] {
      StereoResponse r;
      const grpc::Status s = server_->Stereo(RawPair(16, 16, 2), &r, absl::Seconds(60));
      absl::MutexLock lock(&mu);
      answers.push_back(s);
    });
  }
  {
    absl::MutexLock lock(&mu);
    const auto refused = [&] { return !answers.empty(); };
    mu.Await(absl::Condition(&refused));
    EXPECT_EQ(answers[0].error_code(), grpc::StatusCode::UNAVAILABLE);
    EXPECT_NE(answers[0].error_message().find("queue full"), std::string::npos)
        << answers[0].error_message();
  }
  clock_.Advance(absl::Minutes(2));  // past their 60 s
  log_.gate.Open();
  for (std::thread& t : late) t.join();
  busy.join();
  for (int i = 1; i <= kQueued; ++i) {
    EXPECT_EQ(answers[i].error_code(), grpc::StatusCode::DEADLINE_EXCEEDED)
        << answers[i].error_message();
  }
  // The queue is FIFO with batches of 1: once this is answered, every late
  // call was popped.
  StereoResponse last;
  EXPECT_TRUE(server_->Stereo(RawPair(16, 16, 3), &last).ok());
  EXPECT_EQ(log_.items.load(), items_before + 2);  // the busy call and the last
  EXPECT_TRUE(server_->Serving());
}

TEST_F(FaultTest, ThrowingWorkerFailsOnlyItsBatchWithInternal) {
  ServerSetup setup;
  setup.throwing = true;
  StartServer(setup);
  for (int round = 0; round < 3; ++round) {
    StereoResponse response;
    const grpc::Status s = server_->Stereo(PoisonedPair(), &response);
    EXPECT_EQ(s.error_code(), grpc::StatusCode::INTERNAL);
    EXPECT_NE(s.error_message().find("poisoned pair"), std::string::npos) << s.error_message();
    StereoResponse good;
    const grpc::Status ok = server_->Stereo(RawPair(16, 16, round), &good);
    EXPECT_TRUE(ok.ok()) << ok.error_message();
    EXPECT_EQ(good.disparity().width(), 16u);
  }
  // In a stream the throwing frame ends the stream with INTERNAL.
  grpc::ClientContext context;
  auto stream = server_->stub()->StreamStereo(&context);
  stream->Write(RawPair(16, 16, 1));
  stream->Write(PoisonedPair());
  stream->WritesDone();
  StereoResponse r;
  while (stream->Read(&r)) {
  }
  const grpc::Status s = stream->Finish();
  EXPECT_EQ(s.error_code(), grpc::StatusCode::INTERNAL);
  EXPECT_NE(s.error_message().find("frame 1"), std::string::npos) << s.error_message();
  EXPECT_TRUE(server_->Serving());
  ShutDownExpectingNoOpenStream();
}

TEST_F(FaultTest, ThrowingBatchSparesTheNextBatch) {
  ServerSetup setup;
  setup.throwing = true;
  setup.max_batch_size = 4;
  StartServer(setup);
  std::vector<grpc::Status> statuses(4);
  std::vector<std::thread> callers;
  for (int i = 0; i < 4; ++i) {
    callers.emplace_back([&, i] {
      StereoResponse r;
      statuses[i] = server_->Stereo(i == 0 ? PoisonedPair() : RawPair(16, 16, i), &r);
    });
  }
  for (std::thread& t : callers) t.join();
  EXPECT_EQ(statuses[0].error_code(), grpc::StatusCode::INTERNAL);
  for (const grpc::Status& s : statuses) {
    EXPECT_TRUE(s.ok() || s.error_code() == grpc::StatusCode::INTERNAL) << s.error_message();
  }
  StereoResponse after;
  EXPECT_TRUE(server_->Stereo(RawPair(16, 16, 9), &after).ok());
}

// The depth_server binary under continuous load gets SIGTERM: every call is
// answered OK or refused UNAVAILABLE (never cut off), and it exits 0.
TEST(ServerProcessFaultTest, SigtermUnderLoadAnswersAcceptedCallsAndExitsZero) {
  Subprocess server({BuiltBinary("depth_server"), "--host=127.0.0.1", "--port=0",
                     "--metrics_port=0", "--stereo_engine=sgbm", "--drain_timeout_s=60"});
  ASSERT_TRUE(server.started());
  const auto port = server.WaitForLine("listening on port ([0-9]+)", std::chrono::seconds(60));
  ASSERT_TRUE(port.has_value()) << server.output();
  auto stub = depth::v1::DepthService::NewStub(
      grpc::CreateChannel("127.0.0.1:" + *port, grpc::InsecureChannelCredentials()));

  constexpr int kClients = 8;
  absl::Mutex mu;
  std::map<grpc::StatusCode, int> by_code;
  std::atomic<bool> signalled{false};
  std::vector<std::thread> clients;
  for (int c = 0; c < kClients; ++c) {
    clients.emplace_back([&, c] {
      const StereoRequest request = RawPair(96, 64, c);
      // Until the first refusal after the signal.
      for (int i = 0; i < 100000; ++i) {
        grpc::ClientContext context;
        context.set_deadline(absl::ToChronoTime(absl::Now() + absl::Seconds(30)));
        StereoResponse response;
        const grpc::Status s = stub->EstimateStereo(&context, request, &response);
        if (s.ok()) EXPECT_EQ(response.disparity().width(), 96u);
        {
          absl::MutexLock lock(&mu);
          ++by_code[s.error_code()];
        }
        if (!s.ok() && signalled) break;
      }
    });
  }
  {
    // Under load: the clients have been answered twice over before the signal.
    absl::MutexLock lock(&mu);
    const auto loaded = [&] { return by_code[grpc::StatusCode::OK] >= 2 * kClients; };
    mu.Await(absl::Condition(&loaded));
  }
  signalled = true;
  server.Signal(SIGTERM);
  for (std::thread& t : clients) t.join();
  EXPECT_EQ(server.Wait(), 0) << server.output();
  absl::MutexLock lock(&mu);
  EXPECT_GT(by_code[grpc::StatusCode::OK], kClients);
  for (const auto& [code, count] : by_code) {
    EXPECT_TRUE(code == grpc::StatusCode::OK || code == grpc::StatusCode::UNAVAILABLE)
        << "status " << code << " x" << count;
  }
}

}  // namespace
}  // namespace depth::testing
