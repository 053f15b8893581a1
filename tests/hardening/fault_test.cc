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

class FaultTest : public ::testing::Test {
 protected:
  // A fake (optionally throwing) stereo engine taking `delay_ms` per batch.
  void StartServer(int delay_ms, bool throwing = false, size_t max_batch_size = 1) {
    server::DepthServerOptions options;
    options.build_engines = server::testing::BuildWith([this, throwing](const server::EngineContext&) {
      server::PipelineEngines engines;
      if (throwing) {
        engines.stereo = std::make_unique<ThrowingStereoFactory>(&log_);
      } else {
        engines.stereo = std::make_unique<server::testing::FakeStereoFactory>(&log_, false);
      }
      return engines;
    });
    options.pipeline.stereo_pool.batching.max_batch_size = max_batch_size;
    options.pipeline.stereo_pool.batching.max_queue_delay_us = max_batch_size > 1 ? 50000 : 0;
    server_ = std::make_unique<InProcessServer>(std::move(options));
    ASSERT_TRUE(server_->ok());
    log_.delay_ms = delay_ms;
  }

  // Polls `series` until it equals `value` (true) or 10 s pass (false).
  bool MetricReaches(const std::string& series, double value) {
    for (int i = 0; i < 200; ++i) {
      if (server_->Metric(series) == value) return true;
      absl::SleepFor(absl::Milliseconds(50));
    }
    return false;
  }

  FakeEngineLog log_;
  std::unique_ptr<InProcessServer> server_;
};

TEST_F(FaultTest, ClientCancellingMidStreamClosesTheStream) {
  StartServer(/*delay_ms=*/100);
  grpc::ClientContext context;
  auto stream = server_->stub()->StreamStereo(&context);
  for (int i = 0; i < 4; ++i) ASSERT_TRUE(stream->Write(RawPair(24, 16, i)));
  StereoResponse first;
  ASSERT_TRUE(stream->Read(&first));
  EXPECT_EQ(server_->Metric(kOpenStreams), 1.0);
  context.TryCancel();
  StereoResponse r;
  while (stream->Read(&r)) {
  }
  EXPECT_EQ(stream->Finish().error_code(), grpc::StatusCode::CANCELLED);
  EXPECT_TRUE(MetricReaches(kOpenStreams, 0.0)) << server_->Metric(kOpenStreams);
  EXPECT_TRUE(server_->Serving());
  StereoResponse response;
  EXPECT_TRUE(server_->Stereo(RawPair(24, 16, 9), &response).ok());
}

TEST_F(FaultTest, ClientProcessKilledMidStreamClosesTheStream) {
  StartServer(/*delay_ms=*/200);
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
  ASSERT_TRUE(MetricReaches(kOpenStreams, 1.0)) << client.output();
  absl::SleepFor(absl::Milliseconds(500));  // frames in flight
  client.Signal(SIGKILL);
  EXPECT_EQ(client.Wait(), 128 + SIGKILL);
  EXPECT_TRUE(MetricReaches(kOpenStreams, 0.0)) << server_->Metric(kOpenStreams);
  EXPECT_TRUE(server_->Serving());
  std::filesystem::remove_all(dir);
}

TEST_F(FaultTest, StreamDeadlinePassingWhileFramesQueueEndsTheStream) {
  StartServer(/*delay_ms=*/150);
  grpc::ClientContext context;
  context.set_deadline(absl::ToChronoTime(absl::Now() + absl::Milliseconds(400)));
  auto stream = server_->stub()->StreamStereo(&context);
  for (int i = 0; i < 4; ++i) stream->Write(RawPair(24, 16, i));
  StereoResponse r;
  int answered = 0;
  while (stream->Read(&r)) ++answered;
  EXPECT_EQ(stream->Finish().error_code(), grpc::StatusCode::DEADLINE_EXCEEDED);
  EXPECT_LT(answered, 4);
  EXPECT_TRUE(MetricReaches(kOpenStreams, 0.0));
  EXPECT_TRUE(server_->Serving());
}

TEST_F(FaultTest, UnaryDeadlinePassingInTheQueueIsNeverComputed) {
  StartServer(/*delay_ms=*/300);
  const int items_before = log_.items.load();
  std::thread busy([&] {
    StereoResponse r;
    EXPECT_TRUE(server_->Stereo(RawPair(16, 16, 1), &r).ok());
  });
  absl::SleepFor(absl::Milliseconds(50));
  std::vector<std::thread> late;
  for (int i = 0; i < 4; ++i) {
    late.emplace_back([&] {
      StereoResponse r;
      EXPECT_EQ(server_->Stereo(RawPair(16, 16, 2), &r, absl::Milliseconds(100)).error_code(),
                grpc::StatusCode::DEADLINE_EXCEEDED);
    });
  }
  for (std::thread& t : late) t.join();
  busy.join();
  absl::SleepFor(absl::Milliseconds(200));
  EXPECT_EQ(log_.items.load(), items_before + 1);
  EXPECT_TRUE(server_->Serving());
}

TEST_F(FaultTest, ThrowingWorkerFailsOnlyItsBatchWithInternal) {
  StartServer(/*delay_ms=*/0, /*throwing=*/true);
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
  EXPECT_TRUE(MetricReaches(kOpenStreams, 0.0));
  EXPECT_TRUE(server_->Serving());
}

TEST_F(FaultTest, ThrowingBatchSparesTheNextBatch) {
  StartServer(/*delay_ms=*/0, /*throwing=*/true, /*max_batch_size=*/4);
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

  absl::Mutex mu;
  std::map<grpc::StatusCode, int> by_code;
  std::atomic<bool> signalled{false};
  std::vector<std::thread> clients;
  for (int c = 0; c < 8; ++c) {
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
  absl::SleepFor(absl::Seconds(1));
  signalled = true;
  server.Signal(SIGTERM);
  for (std::thread& t : clients) t.join();
  EXPECT_EQ(server.Wait(), 0) << server.output();
  absl::MutexLock lock(&mu);
  EXPECT_GT(by_code[grpc::StatusCode::OK], 8);
  for (const auto& [code, count] : by_code) {
    EXPECT_TRUE(code == grpc::StatusCode::OK || code == grpc::StatusCode::UNAVAILABLE)
        << "status " << code << " x" << count;
  }
}

}  // namespace
}  // namespace depth::testing
