#include "server/scheduling/depth_pipeline.h"

#include <gtest/gtest.h>

#include <future>

#include "absl/synchronization/notification.h"
#include "tests/server/fake_engines.h"

namespace depth::server {
namespace {

using testing::FakeEngineLog;
using testing::FakeStereoEngine;

// The fake engine with a fixed cost estimate; its instances wait for `gate`
// (when set) before computing, so a test can hold the stereo worker busy.
class EstimatingFactory final : public StereoEngineFactory {
 public:
  EstimatingFactory(FakeEngineLog* log, absl::Duration estimate, absl::Notification* gate)
      : log_(log), estimate_(estimate), gate_(gate) {}
  absl::StatusOr<std::unique_ptr<StereoEngine>> CreateInstance() override {
    return std::make_unique<Gated>(log_, gate_);
  }
  EngineIdentity Identity() const override { return {"fake_stereo", "test"}; }
  bool NeedsMono() const override { return false; }
  std::optional<absl::Duration> EstimateCompute(int, int, int, int) const override {
    return estimate_;
  }

 private:
  class Gated final : public StereoEngine {
   public:
    Gated(FakeEngineLog* log, absl::Notification* gate) : engine_(log), gate_(gate) {}
    absl::StatusOr<std::vector<StereoOutput>> Run(
        absl::Span<const StereoInput* const> batch) override {
      if (gate_) gate_->WaitForNotification();
      return engine_.Run(batch);
    }

   private:
    FakeStereoEngine engine_;
    absl::Notification* gate_;
  };

  FakeEngineLog* log_;
  absl::Duration estimate_;
  absl::Notification* gate_;
};

StereoJob Job(absl::Time deadline) {
  StereoJob job;
  job.input.left_rgb = cv::Mat(8, 8, CV_8UC3, cv::Scalar(80, 80, 80));
  job.input.right_rgb = job.input.left_rgb.clone();
  job.input.iterations = 8;
  job.input.min_iterations = 4;
  job.input.deadline = job.deadline = deadline;
  return job;
}

std::unique_ptr<DepthPipeline> MakePipeline(StereoEngineFactory* factory, const Clock* clock) {
  PipelineOptions options;
  options.clock = clock;
  auto pipeline = DepthPipeline::Create(options, factory, nullptr, nullptr);
  EXPECT_TRUE(pipeline.ok()) << pipeline.status();
  return std::move(*pipeline);
}

TEST(DepthPipelineTest, ABudgetTheEstimateCannotCoverIsRefusedAtOnce) {
  FakeEngineLog log;
  FakeClock clock;
  EstimatingFactory factory(&log, absl::Seconds(2), nullptr);
  auto pipeline = MakePipeline(&factory, &clock);
  absl::Status s = pipeline->SubmitStereo(Job(clock.Now() + absl::Seconds(1)),
                                          [](absl::StatusOr<StereoJobResult>) { FAIL(); });
  EXPECT_EQ(s.code(), absl::StatusCode::kDeadlineExceeded);
  EXPECT_NE(s.message().find("latency budget"), absl::string_view::npos) << s;
  EXPECT_EQ(log.items.load(), 0);
}

TEST(DepthPipelineTest, AJobWhoseTimeRanOutWhileQueuedIsDroppedUncomputed) {
  FakeEngineLog log;
  FakeClock clock;
  absl::Notification gate;
  EstimatingFactory factory(&log, absl::Seconds(1), &gate);
  auto pipeline = MakePipeline(&factory, &clock);
  std::promise<absl::Status> first, second;
  // The first job holds the worker; the second fits its budget when submitted.
  ASSERT_TRUE(pipeline
                  ->SubmitStereo(Job(absl::InfiniteFuture()),
                                 [&first](absl::StatusOr<StereoJobResult> r) {
                                   first.set_value(r.status());
                                 })
                  .ok());
  ASSERT_TRUE(pipeline
                  ->SubmitStereo(Job(clock.Now() + absl::Milliseconds(1500)),
                                 [&second](absl::StatusOr<StereoJobResult> r) {
                                   second.set_value(r.status());
                                 })
                  .ok());
  // 600 ms later the 900 ms left cannot cover the one-second minimum.
  clock.Advance(absl::Milliseconds(600));
  gate.Notify();
  EXPECT_TRUE(first.get_future().get().ok());
  EXPECT_EQ(second.get_future().get().code(), absl::StatusCode::kDeadlineExceeded);
  EXPECT_EQ(log.items.load(), 1);
}

}  // namespace
}  // namespace depth::server
