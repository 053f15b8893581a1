// The call path shared by unary calls and streams, without gRPC: refusals
// before decoding, the latency-budget deadline, and completion through the
// executor only.
#include "server/service/calls.h"

#include <gtest/gtest.h>

#include <deque>
#include <functional>
#include <memory>

#include <opencv2/core.hpp>

#include "absl/synchronization/mutex.h"
#include "absl/synchronization/notification.h"
#include "proto/wire/image_codec.h"
#include "tests/server/fake_engines.h"

namespace depth::server {
namespace {

// Holds every task until the test runs them, so that nothing completes
// behind its back.
class ManualExecutor final : public Executor {
 public:
  absl::Status TrySchedule(std::function<void()> task, const Flow& flow) override {
    Schedule(std::move(task), flow);
    return absl::OkStatus();
  }
  void Schedule(std::function<void()> task, const Flow&) override {
    absl::MutexLock lock(&mu_);
    tasks_.push_back(std::move(task));
  }
  // Waits for a task, then runs it on this thread.
  void RunOne() {
    std::function<void()> task;
    {
      absl::MutexLock lock(&mu_);
      mu_.Await(absl::Condition(
          +[](std::deque<std::function<void()>>* t) { return !t->empty(); }, &tasks_));
      task = std::move(tasks_.front());
      tasks_.pop_front();
    }
    task();
  }

 private:
  absl::Mutex mu_;
  std::deque<std::function<void()>> tasks_ ABSL_GUARDED_BY(mu_);
};

depth::v1::StereoRequest PairRequest(int width, int height) {
  const cv::Mat rgb(height, width, CV_8UC3, cv::Scalar(40, 80, 120));
  depth::v1::StereoRequest request;
  *request.mutable_left() = *wire::EncodeImage(rgb);
  *request.mutable_right() = *wire::EncodeImage(rgb);
  return request;
}

class CallsTest : public ::testing::Test {
 protected:
  void SetUp() override {
    PipelineEngines engines;
    engines.stereo = std::make_unique<testing::FakeStereoFactory>(&log_, /*needs_mono=*/false);
    PipelineOptions options;
    options.clock = &clock_;
    auto pipeline = DepthPipeline::Create(options, std::move(engines), nullptr);
    ASSERT_TRUE(pipeline.ok()) << pipeline.status();
    pipeline_ = std::move(*pipeline);
    env_ = CallEnvironment{pipeline_.get(), &executor_, &metrics_, &info_, &limits_, &clock_};
  }

  testing::FakeEngineLog log_;
  FakeClock clock_;
  ManualExecutor executor_;
  ServerMetrics metrics_;
  depth::v1::ServerInfo info_;
  RequestLimits limits_;
  std::unique_ptr<DepthPipeline> pipeline_;
  CallEnvironment env_;
};

TEST_F(CallsTest, ACallAlreadyOverIsRefusedBeforeItsRequestIsDecoded) {
  // An empty request would be INVALID_ARGUMENT once decoded.
  const depth::v1::StereoRequest empty;
  CallStart cancelled{clock_.Now(), absl::InfiniteFuture(), [] { return true; }};
  EXPECT_EQ(DecodeStereo(env_, empty, empty.options(), cancelled).status().code(),
            absl::StatusCode::kCancelled);
  CallStart late{clock_.Now() - absl::Seconds(2), clock_.Now() - absl::Seconds(1), nullptr};
  EXPECT_EQ(DecodeStereo(env_, empty, empty.options(), late).status().code(),
            absl::StatusCode::kDeadlineExceeded);
  const depth::v1::MonoRequest mono;
  EXPECT_EQ(DecodeMono(env_, mono, cancelled).status().code(), absl::StatusCode::kCancelled);
  CallStart open{clock_.Now(), absl::InfiniteFuture(), nullptr};
  EXPECT_EQ(DecodeStereo(env_, empty, empty.options(), open).status().code(),
            absl::StatusCode::kInvalidArgument);
}

TEST_F(CallsTest, TheLatencyBudgetTightensTheCallsDeadline) {
  const absl::Time start = clock_.Now();
  EXPECT_EQ(BudgetDeadline({start, absl::InfiniteFuture(), nullptr}, 0), absl::InfiniteFuture());
  EXPECT_EQ(BudgetDeadline({start, absl::InfiniteFuture(), nullptr}, 250),
            start + absl::Milliseconds(250));
  EXPECT_EQ(BudgetDeadline({start, start + absl::Milliseconds(100), nullptr}, 250),
            start + absl::Milliseconds(100));
  depth::v1::StereoRequest request = PairRequest(32, 24);
  request.mutable_options()->set_latency_budget_ms(300);
  absl::StatusOr<DecodedStereo> decoded =
      DecodeStereo(env_, request, request.options(), {start, absl::InfiniteFuture(), nullptr});
  ASSERT_TRUE(decoded.ok()) << decoded.status();
  EXPECT_EQ(decoded->prepared.job.deadline, start + absl::Milliseconds(300));
  EXPECT_EQ(decoded->prepared.job.input.deadline, start + absl::Milliseconds(300));
}

TEST_F(CallsTest, TheResponseIsCompletedOnTheExecutorNotOnTheWorker) {
  const absl::Time start = clock_.Now();
  depth::v1::StereoRequest request = PairRequest(32, 24);
  request.mutable_options()->set_encoding(depth::v1::MAP_ENCODING_PNG16);
  absl::StatusOr<DecodedStereo> decoded =
      DecodeStereo(env_, request, request.options(), {start, absl::InfiniteFuture(), nullptr});
  ASSERT_TRUE(decoded.ok()) << decoded.status();
  depth::v1::StereoResponse response;
  absl::Notification done;
  absl::Status status = absl::UnknownError("not called");
  ASSERT_TRUE(SubmitStereo(env_, *std::move(decoded), &response,
                           [&](absl::Status s, ComputedState) {
                             status = std::move(s);
                             done.Notify();
                           })
                  .ok());
  clock_.Advance(absl::Milliseconds(40));
  // The worker computed and handed the result to the executor; nothing is
  // encoded until the executor runs it.
  executor_.RunOne();
  ASSERT_TRUE(done.HasBeenNotified());
  ASSERT_TRUE(status.ok()) << status;
  EXPECT_EQ(log_.items.load(), 1);
  EXPECT_EQ(response.disparity().encoding(), depth::v1::MAP_ENCODING_PNG16);
  EXPECT_EQ(response.disparity().width(), 32u);
  EXPECT_EQ(response.timings().total_ms(), 40) << "timed on the server's clock";
}

}  // namespace
}  // namespace depth::server
