#include "server/scheduling/depth_pipeline.h"

#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <future>
#include <string>
#include <vector>

#include <opencv2/imgproc.hpp>

#include "absl/strings/str_cat.h"
#include "absl/synchronization/mutex.h"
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
  std::optional<absl::Duration> EstimateCompute(int, int, int, int,
                                                const StereoInput&) const override {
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

std::unique_ptr<DepthPipeline> MakePipeline(std::unique_ptr<StereoEngineFactory> factory,
                                            const Clock* clock) {
  PipelineOptions options;
  options.clock = clock;
  auto pipeline = DepthPipeline::Create(options, {std::move(factory)}, nullptr);
  EXPECT_TRUE(pipeline.ok()) << pipeline.status();
  return std::move(*pipeline);
}

TEST(DepthPipelineTest, ABudgetTheEstimateCannotCoverIsRefusedAtOnce) {
  FakeEngineLog log;
  FakeClock clock;
  auto pipeline =
      MakePipeline(std::make_unique<EstimatingFactory>(&log, absl::Seconds(2), nullptr), &clock);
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
  auto pipeline =
      MakePipeline(std::make_unique<EstimatingFactory>(&log, absl::Seconds(1), &gate), &clock);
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
// The fake engine (disparity = gray / 8, confidence 0.75, scaled mono = 4 x
// mono) with a memory estimate of bytes_per_pixel per pixel of each pair.
class MemoryFactory final : public StereoEngineFactory {
 public:
  MemoryFactory(FakeEngineLog* log, int64_t bytes_per_pixel, bool needs_mono = false)
      : log_(log), bytes_per_pixel_(bytes_per_pixel), needs_mono_(needs_mono) {}
  absl::StatusOr<std::unique_ptr<StereoEngine>> CreateInstance() override {
    return std::make_unique<FakeStereoEngine>(log_);
  }
  EngineIdentity Identity() const override { return {"fake_stereo", "test"}; }
  bool NeedsMono() const override { return needs_mono_; }
  std::optional<int64_t> EstimatePeakBytes(int width, int height, int batch,
                                           const StereoInput&) const override {
    return bytes_per_pixel_ * width * height * batch;
  }

 private:
  FakeEngineLog* log_;
  int64_t bytes_per_pixel_;
  bool needs_mono_;
};

// Smooth, non-constant content so that resizing changes it.
StereoJob PatternJob(int width, int height) {
  StereoJob job;
  job.input.left_rgb = cv::Mat(height, width, CV_8UC3);
  job.input.mono_left = cv::Mat(height, width, CV_32F);
  for (int y = 0; y < height; ++y) {
    for (int x = 0; x < width; ++x) {
      const auto v = uchar((x * 7 + y * 13) % 256);
      job.input.left_rgb.at<cv::Vec3b>(y, x) = cv::Vec3b(v, v, v);
      job.input.mono_left.at<float>(y, x) = float((x * 3 + y) % 17) / 16.0f;
    }
  }
  job.input.right_rgb = job.input.left_rgb.clone();
  job.input.mono_right = job.input.mono_left.clone();
  job.input.iterations = 8;
  return job;
}

std::unique_ptr<DepthPipeline> MakeBudgetedPipeline(std::unique_ptr<StereoEngineFactory> factory,
                                                    int64_t budget_bytes, int workers = 1) {
  PipelineOptions options;
  options.memory_budget_bytes = budget_bytes;
  options.stereo_pool.workers = workers;
  options.stereo_pool.batching.max_batch_size = 1;
  auto pipeline = DepthPipeline::Create(options, {std::move(factory)}, nullptr);
  EXPECT_TRUE(pipeline.ok()) << pipeline.status();
  return std::move(*pipeline);
}

// The job's result, back at the request's size.
absl::StatusOr<StereoJobResult> RunJob(DepthPipeline& pipeline, StereoJob job) {
  std::promise<absl::StatusOr<StereoJobResult>> promise;
  auto future = promise.get_future();
  absl::Status s =
      pipeline.SubmitStereo(std::move(job), [&promise](absl::StatusOr<StereoJobResult> r) {
        promise.set_value(std::move(r));
      });
  if (!s.ok()) return s;
  absl::StatusOr<StereoJobResult> result = future.get();
  if (result.ok()) RestoreFullSize(&*result);
  return result;
}

double MaxAbsDiff(const cv::Mat& a, const cv::Mat& b) {
  return cv::norm(a, b, cv::NORM_INF);
}

TEST(DepthPipelineMemoryTest, APairThatCanNeverFitIsRefusedAtOnceNamingEstimateBudgetAndLargest) {
  FakeEngineLog log;
  // 100 x 50 fits exactly.
  auto pipeline = MakeBudgetedPipeline(std::make_unique<MemoryFactory>(&log, 10), 10 * 100 * 50);
  absl::StatusOr<StereoJobResult> r = RunJob(*pipeline, PatternJob(200, 100));
  ASSERT_EQ(r.status().code(), absl::StatusCode::kResourceExhausted) << r.status();
  const std::string message(r.status().message());
  EXPECT_NE(message.find("200x100 needs an estimated"), std::string::npos) << message;
  EXPECT_NE(message.find("(200000 bytes)"), std::string::npos) << message;
  EXPECT_NE(message.find("memory budget of"), std::string::npos) << message;
  EXPECT_NE(message.find("(50000 bytes)"), std::string::npos) << message;
  EXPECT_NE(message.find("100x50 (5000 pixels)"), std::string::npos) << message;
  EXPECT_NE(message.find("options.inference_scale >= 2.00"), std::string::npos) << message;
  EXPECT_EQ(log.items.load(), 0);
  // What fits still runs.
  EXPECT_TRUE(RunJob(*pipeline, PatternJob(100, 50)).ok());
}

TEST(DepthPipelineMemoryTest, AllowDownscalePicksTheSmallestFittingScaleAndAnswersAtFullSize) {
  FakeEngineLog log;
  const int64_t budget = 10 * 64 * 32;
  auto pipeline = MakeBudgetedPipeline(std::make_unique<MemoryFactory>(&log, 10), budget);
  StereoJob job = PatternJob(200, 100);
  job.allow_downscale = true;
  absl::StatusOr<StereoJobResult> r = RunJob(*pipeline, std::move(job));
  ASSERT_TRUE(r.ok()) << r.status();
  const double s = r->inference_scale;
  const cv::Size ran = ScaledSize({200, 100}, s);
  EXPECT_LE(10 * ran.area(), budget);
  const cv::Size finer = ScaledSize({200, 100}, s - 0.01);
  EXPECT_GT(10 * finer.area(), budget) << "scale " << s << " is not the smallest";
  EXPECT_EQ(r->output.disparity.size(), cv::Size(200, 100));
  EXPECT_EQ(r->output.confidence.size(), cv::Size(200, 100));
  EXPECT_EQ(r->mono_left.size(), cv::Size(200, 100));
}

// inference_scale by its definition (REFERENCE.md section 10): the engine
// sees the pair resized with INTER_LINEAR to round(W/s) x round(H/s); its
// disparity and scaled mono come back resized with INTER_LINEAR times s, its
// confidence resized.
TEST(DepthPipelineMemoryTest, InferenceScaleRunsTheEngineOnTheResizedPairAndScalesBack) {
  FakeEngineLog log;
  auto pipeline =
      MakeBudgetedPipeline(std::make_unique<MemoryFactory>(&log, 1, /*needs_mono=*/true), 0);
  const StereoJob job = PatternJob(75, 41);
  StereoJob scaled = PatternJob(75, 41);
  scaled.inference_scale = 2.5f;
  absl::StatusOr<StereoJobResult> r = RunJob(*pipeline, std::move(scaled));
  ASSERT_TRUE(r.ok()) << r.status();
  EXPECT_FLOAT_EQ(r->inference_scale, 2.5f);
  // round(75 / 2.5) = 30, round(41 / 2.5) = round(16.4) = 16.
  const cv::Size small(30, 16);
  cv::Mat left_small, gray, disparity_small, mono_small;
  cv::resize(job.input.left_rgb, left_small, small, 0, 0, cv::INTER_LINEAR);
  cv::cvtColor(left_small, gray, cv::COLOR_RGB2GRAY);
  gray.convertTo(disparity_small, CV_32F, 1.0 / 8);
  cv::Mat expected_disparity, expected_scaled_mono;
  const cv::Size full_size = job.input.left_rgb.size();
  cv::resize(disparity_small, expected_disparity, full_size, 0, 0, cv::INTER_LINEAR);
  expected_disparity *= 2.5;
  cv::resize(job.input.mono_left, mono_small, small, 0, 0, cv::INTER_LINEAR);
  cv::resize(mono_small * 4, expected_scaled_mono, full_size, 0, 0, cv::INTER_LINEAR);
  expected_scaled_mono *= 2.5;
  EXPECT_LT(MaxAbsDiff(r->output.disparity, expected_disparity), 1e-4);
  EXPECT_LT(MaxAbsDiff(r->output.scaled_mono_left, expected_scaled_mono), 1e-4);
  EXPECT_LT(MaxAbsDiff(r->output.confidence, cv::Mat(41, 75, CV_32F, cv::Scalar(0.75))), 1e-6);
  // The response's mono maps are the client's own, untouched.
  EXPECT_EQ(MaxAbsDiff(r->mono_left, job.input.mono_left), 0);
  // Scale 1 (and 0) run at full size.
  StereoJob full = PatternJob(75, 41);
  full.inference_scale = 1;
  absl::StatusOr<StereoJobResult> f = RunJob(*pipeline, std::move(full));
  ASSERT_TRUE(f.ok());
  EXPECT_FLOAT_EQ(f->inference_scale, 1);
  cv::Mat full_gray, full_disparity;
  cv::cvtColor(job.input.left_rgb, full_gray, cv::COLOR_RGB2GRAY);
  full_gray.convertTo(full_disparity, CV_32F, 1.0 / 8);
  EXPECT_EQ(MaxAbsDiff(f->output.disparity, full_disparity), 0);
}

// The mono maps' resize follows PyTorch's bilinear interpolation with
// align_corners=false (no antialiasing): source coordinate (x + 0.5) * in /
// out - 0.5, clamped at 0, neighbours clamped at the border. cv::resize with
// INTER_LINEAR on floats computes the same.
TEST(DepthPipelineMemoryTest, ResizeMapIsBilinearWithoutAlignedCorners) {
  cv::Mat map(13, 29, CV_32F);
  cv::randu(map, 0.0f, 1.0f);
  for (const cv::Size out : {cv::Size(11, 5), cv::Size(12, 7), cv::Size(47, 31)}) {
    const cv::Mat resized = ResizeMap(map, out);
    double worst = 0;
    for (int y = 0; y < out.height; ++y) {
      for (int x = 0; x < out.width; ++x) {
        const auto source = [](int i, int in, int out_size) {
          return std::max(0.0, (i + 0.5) * in / out_size - 0.5);
        };
        const double sy = source(y, map.rows, out.height), sx = source(x, map.cols, out.width);
        const int y0 = int(sy), x0 = int(sx);
        const int y1 = std::min(y0 + 1, map.rows - 1), x1 = std::min(x0 + 1, map.cols - 1);
        const double fy = sy - y0, fx = sx - x0;
        const double expected =
            (1 - fy) * ((1 - fx) * map.at<float>(y0, x0) + fx * map.at<float>(y0, x1)) +
            fy * ((1 - fx) * map.at<float>(y1, x0) + fx * map.at<float>(y1, x1));
        worst = std::max(worst, std::abs(expected - resized.at<float>(y, x)));
      }
    }
    EXPECT_LT(worst, 1e-5) << out;
  }
}

TEST(DepthPipelineMemoryTest, ScaledSizeRoundsHalvesToEvenLikeTheReference) {
  EXPECT_EQ(ScaledSize({75, 41}, 2.5), cv::Size(30, 16));
  // 5 / 2 = 2.5 -> 2, 7 / 2 = 3.5 -> 4.
  EXPECT_EQ(ScaledSize({5, 7}, 2), cv::Size(2, 4));
  EXPECT_EQ(ScaledSize({5, 7}, 1), cv::Size(5, 7));
  EXPECT_EQ(ScaledSize({5, 7}, 0), cv::Size(5, 7));
}

// Two workers, each pair needing 60% of the budget: the second waits until
// the first has finished, so the reservations never exceed the budget.
TEST(DepthPipelineMemoryTest, PairsThatFitOnlyOneAtATimeWaitForEachOther) {
  FakeEngineLog log;
  const int64_t budget = 10 * 100 * 50 * 10 / 6;
  auto pipeline =
      MakeBudgetedPipeline(std::make_unique<MemoryFactory>(&log, 10), budget, /*workers=*/2);
  // The first pair computes, holding its room, while the other worker waits
  // for room.
  log.gate.Close();
  std::vector<std::promise<absl::StatusOr<StereoJobResult>>> promises(4);
  for (auto& promise : promises) {
    ASSERT_TRUE(pipeline
                    ->SubmitStereo(PatternJob(100, 50),
                                   [&promise](absl::StatusOr<StereoJobResult> r) {
                                     promise.set_value(std::move(r));
                                   })
                    .ok());
  }
  log.gate.AwaitArrivals(1);
  EXPECT_EQ(pipeline->memory().in_use(), 10 * 100 * 50);
  log.gate.Open();
  for (auto& promise : promises) EXPECT_TRUE(promise.get_future().get().ok());
  EXPECT_EQ(pipeline->memory().peak_in_use(), 10 * 100 * 50);
  EXPECT_EQ(pipeline->memory().in_use(), 0);
}

TEST(DepthPipelineMemoryTest, LargestFullScaleIsTheBiggestSizeOfTheAspectThatFits) {
  FakeEngineLog log;
  auto pipeline =
      MakeBudgetedPipeline(std::make_unique<MemoryFactory>(&log, 10), 10 * 1600 * 900);
  const LargestFit fit = pipeline->LargestFullScale(16, 9, StereoInput{});
  EXPECT_EQ(fit.width, 1600);
  EXPECT_EQ(fit.height, 900);
}

namespace {

// Records, per engine instance, the size of every input it computed: warm-up
// must reach every worker, not whichever took one job.
struct InstanceLog {
  absl::Mutex mu;
  // One entry per instance, in creation order: "WxH/iN/mono" per input.
  std::vector<std::vector<std::string>> runs ABSL_GUARDED_BY(mu);
  int NewInstance() {
    absl::MutexLock lock(&mu);
    runs.emplace_back();
    return int(runs.size()) - 1;
  }
  void Add(int instance, std::string what) {
    absl::MutexLock lock(&mu);
    runs[size_t(instance)].push_back(std::move(what));
  }
  std::vector<std::vector<std::string>> Runs() {
    absl::MutexLock lock(&mu);
    return runs;
  }
};

class RecordingStereoFactory final : public StereoEngineFactory {
 public:
  RecordingStereoFactory(InstanceLog* log, bool fail) : log_(log), fail_(fail) {}
  absl::StatusOr<std::unique_ptr<StereoEngine>> CreateInstance() override {
    return std::make_unique<Engine>(log_, log_->NewInstance(), fail_);
  }
  EngineIdentity Identity() const override { return {"recording_stereo", "test"}; }
  bool NeedsMono() const override { return true; }
  std::optional<int64_t> EstimatePeakBytes(int width, int height, int, const StereoInput&) const override {
    return 1000 + int64_t(width) * height;
  }

 private:
  class Engine final : public StereoEngine {
   public:
    Engine(InstanceLog* log, int id, bool fail) : log_(log), id_(id), fail_(fail) {}
    absl::StatusOr<std::vector<StereoOutput>> Run(
        absl::Span<const StereoInput* const> batch) override {
      if (fail_) return absl::InternalError("no kernel for this shape");
      std::vector<StereoOutput> out;
      for (const StereoInput* in : batch) {
        log_->Add(id_, absl::StrCat(in->left_rgb.cols, "x", in->left_rgb.rows, "/i",
                                    in->iterations, in->mono_left.size() == in->left_rgb.size()
                                                        ? "/mono" : ""));
        StereoOutput o;
        o.disparity = cv::Mat::zeros(in->left_rgb.size(), CV_32F);
        out.push_back(std::move(o));
      }
      return out;
    }

   private:
    InstanceLog* log_;
    int id_;
    bool fail_;
  };
  InstanceLog* log_;
  bool fail_;
};

class RecordingMonoFactory final : public MonoEngineFactory {
 public:
  explicit RecordingMonoFactory(InstanceLog* log) : log_(log) {}
  absl::StatusOr<std::unique_ptr<MonoEngine>> CreateInstance() override {
    return std::make_unique<Engine>(log_, log_->NewInstance());
  }
  EngineIdentity Identity() const override { return {"recording_mono", "test"}; }

 private:
  class Engine final : public MonoEngine {
   public:
    Engine(InstanceLog* log, int id) : log_(log), id_(id) {}
    absl::StatusOr<std::vector<cv::Mat>> Run(absl::Span<const cv::Mat* const> images) override {
      log_->Add(id_, absl::StrCat(images.size(), "@", images[0]->cols, "x", images[0]->rows));
      std::vector<cv::Mat> out;
      for (const cv::Mat* image : images) out.push_back(cv::Mat::zeros(image->size(), CV_32F));
      return out;
    }

   private:
    InstanceLog* log_;
    int id_;
  };
  InstanceLog* log_;
};

TEST(DepthPipelineWarmUpTest, EveryWorkerOfBothPoolsComputesEverySizeBeforeCreateReturns) {
  InstanceLog stereo_log, vfm_log;
  PipelineOptions options;
  options.stereo_pool.workers = 3;
  options.vfm_pool.workers = 2;
  options.warm_up.sizes = {cv::Size(64, 48), cv::Size(32, 16)};
  PipelineEngines engines;
  engines.stereo = std::make_unique<RecordingStereoFactory>(&stereo_log, false);
  engines.vfm = std::make_unique<RecordingMonoFactory>(&vfm_log);
  auto pipeline = DepthPipeline::Create(options, std::move(engines), nullptr);
  ASSERT_TRUE(pipeline.ok()) << pipeline.status();
  const std::vector<std::string> stereo_runs = {"64x48/i2/mono", "32x16/i2/mono"};
  const std::vector<std::vector<std::string>> stereo = stereo_log.Runs();
  ASSERT_EQ(stereo.size(), 3u);
  for (const auto& runs : stereo) EXPECT_EQ(runs, stereo_runs);
  // The VFM warms up on pairs, as stereo jobs send them.
  const std::vector<std::string> vfm_runs = {"2@64x48", "2@32x16"};
  const std::vector<std::vector<std::string>> vfm = vfm_log.Runs();
  ASSERT_EQ(vfm.size(), 2u);
  for (const auto& runs : vfm) EXPECT_EQ(runs, vfm_runs);
}

TEST(DepthPipelineWarmUpTest, AFailingWarmUpFailsCreateNamingThePool) {
  InstanceLog log;
  PipelineOptions options;
  options.warm_up.sizes = {cv::Size(16, 16)};
  PipelineEngines engines;
  engines.stereo = std::make_unique<RecordingStereoFactory>(&log, true);
  auto pipeline = DepthPipeline::Create(options, std::move(engines), nullptr);
  ASSERT_EQ(pipeline.status().code(), absl::StatusCode::kInternal);
  EXPECT_EQ(pipeline.status().message(), "stereo warm-up failed: no kernel for this shape");
}

TEST(DepthPipelineWarmUpTest, ASizeBeyondTheBudgetWarmsUpAtTheScaleItWouldRunAt) {
  InstanceLog log;
  PipelineOptions options;
  options.memory_budget_bytes = 1000 + 100 * 50;  // see EstimatePeakBytes
  options.warm_up.sizes = {cv::Size(200, 100)};
  PipelineEngines engines;
  engines.stereo = std::make_unique<RecordingStereoFactory>(&log, false);
  auto pipeline = DepthPipeline::Create(options, std::move(engines), nullptr);
  ASSERT_TRUE(pipeline.ok()) << pipeline.status();
  EXPECT_EQ(log.Runs(), std::vector<std::vector<std::string>>{{"100x50/i2/mono"}});
}

TEST(DepthPipelineWarmUpTest, WorkersWarmingUpAtOnceHoldTheMemoryBudgetAsBatchesDo) {
  InstanceLog log;
  PipelineOptions options;
  options.stereo_pool.workers = 3;
  options.memory_budget_bytes = 1000 + 64 * 48;  // one warm-up at a time
  options.warm_up.sizes = {cv::Size(64, 48)};
  PipelineEngines engines;
  engines.stereo = std::make_unique<RecordingStereoFactory>(&log, false);
  auto pipeline = DepthPipeline::Create(options, std::move(engines), nullptr);
  ASSERT_TRUE(pipeline.ok()) << pipeline.status();
  EXPECT_EQ(log.Runs().size(), 3u);
  EXPECT_EQ((*pipeline)->memory().peak_in_use(), 1000 + 64 * 48);
  EXPECT_EQ((*pipeline)->memory().in_use(), 0);
}

TEST(DepthPipelineWarmUpTest, SizesThatCannotWorkAreRefusedBeforeAnyEngineRuns) {
  InstanceLog log;
  for (const cv::Size size : {cv::Size(0, 16), cv::Size(200, 100)}) {
    PipelineOptions options;
    options.memory_budget_bytes = 999;  // not even one pixel fits
    options.warm_up.sizes = {size};
    PipelineEngines engines;
    engines.stereo = std::make_unique<RecordingStereoFactory>(&log, false);
    auto pipeline = DepthPipeline::Create(options, std::move(engines), nullptr);
    ASSERT_EQ(pipeline.status().code(), absl::StatusCode::kInvalidArgument) << size;
    EXPECT_NE(pipeline.status().message().find(absl::StrCat("warm-up size ", size.width, "x",
                                                            size.height)),
              absl::string_view::npos)
        << pipeline.status();
  }
  EXPECT_TRUE(log.Runs().empty());
}

}  // namespace
}  // namespace depth::server
