// A device allocation failure (c10::OutOfMemoryError, as CUDA's caching
// allocator throws it) fails that batch alone with RESOURCE_EXHAUSTED naming
// the batch and the estimate, through a real pipeline, which keeps serving.
#include "server/engines/device_memory_guard.h"

#include <gtest/gtest.h>

#include <atomic>
#include <future>
#include <memory>
#include <string>
#include <vector>

#include <c10/util/Exception.h>

#include "server/scheduling/depth_pipeline.h"

namespace depth::server {
namespace {

// Throws as CUDA's allocator does on the calls `failing` counts down; zero
// maps otherwise.
struct Failures {
  std::atomic<int> failing{0};
  void MaybeThrow() {
    if (failing.fetch_sub(1) > 0) {
      throw c10::OutOfMemoryError({__func__, __FILE__, uint32_t(__LINE__)},
                                  "CUDA out of memory. Tried to allocate 2.00 GiB");
    }
  }
};

class ThrowingStereoFactory final : public StereoEngineFactory {
 public:
  explicit ThrowingStereoFactory(Failures* failures) : failures_(failures) {}
  absl::StatusOr<std::unique_ptr<StereoEngine>> CreateInstance() override {
    return std::make_unique<Engine>(failures_);
  }
  EngineIdentity Identity() const override { return {"throwing_stereo", "test"}; }
  bool NeedsMono() const override { return false; }
  std::optional<int64_t> EstimatePeakBytes(int width, int height, int batch,
                                           const StereoInput&) const override {
    return int64_t(width) * height * batch * 1000;
  }

 private:
  class Engine final : public StereoEngine {
   public:
    explicit Engine(Failures* failures) : failures_(failures) {}
    absl::StatusOr<std::vector<StereoOutput>> Run(
        absl::Span<const StereoInput* const> batch) override {
      failures_->MaybeThrow();
      std::vector<StereoOutput> out(batch.size());
      for (size_t i = 0; i < batch.size(); ++i) {
        out[i].disparity = cv::Mat::zeros(batch[i]->left_rgb.size(), CV_32F);
      }
      return out;
    }

   private:
    Failures* failures_;
  };
  Failures* failures_;
};

class ThrowingMonoFactory final : public MonoEngineFactory {
 public:
  explicit ThrowingMonoFactory(Failures* failures) : failures_(failures) {}
  absl::StatusOr<std::unique_ptr<MonoEngine>> CreateInstance() override {
    return std::make_unique<Engine>(failures_);
  }
  EngineIdentity Identity() const override { return {"throwing_mono", "test"}; }
  std::optional<int64_t> EstimatePeakBytes(int, int, int) const override { return std::nullopt; }

 private:
  class Engine final : public MonoEngine {
   public:
    explicit Engine(Failures* failures) : failures_(failures) {}
    absl::StatusOr<std::vector<cv::Mat>> Run(absl::Span<const cv::Mat* const> images) override {
      failures_->MaybeThrow();
      std::vector<cv::Mat> out;
      for (const cv::Mat* image : images) out.push_back(cv::Mat::ones(image->size(), CV_32F));
      return out;
    }

   private:
    Failures* failures_;
  };
  Failures* failures_;
};

absl::Status RunStereo(DepthPipeline& pipeline, bool want_mono) {
  StereoJob job;
  job.input.left_rgb = cv::Mat(48, 64, CV_8UC3, cv::Scalar(10, 20, 30));
  job.input.right_rgb = job.input.left_rgb.clone();
  job.input.iterations = 1;
  job.want_mono = want_mono;
  std::promise<absl::Status> done;
  absl::Status submitted = pipeline.SubmitStereo(
      std::move(job), [&done](absl::StatusOr<StereoJobResult> r) { done.set_value(r.status()); });
  if (!submitted.ok()) return submitted;
  return done.get_future().get();
}

TEST(DeviceMemoryGuardTest, AnOutOfMemoryBatchIsResourceExhaustedAndTheNextOneRuns) {
  Failures failures;
  PipelineEngines engines;
  engines.stereo = GuardDeviceMemory(std::make_unique<ThrowingStereoFactory>(&failures));
  auto pipeline = DepthPipeline::Create(PipelineOptions{}, std::move(engines), nullptr);
  ASSERT_TRUE(pipeline.ok()) << pipeline.status();
  failures.failing = 1;
  const absl::Status oom = RunStereo(**pipeline, false);
  ASSERT_EQ(oom.code(), absl::StatusCode::kResourceExhausted) << oom;
  const std::string message(oom.message());
  EXPECT_NE(message.find("out of device memory computing a batch of 1 64x48 pair(s)"),
            std::string::npos) << message;
  EXPECT_NE(message.find("(3072000 bytes)"), std::string::npos) << message;
  EXPECT_NE(message.find("CUDA out of memory. Tried to allocate 2.00 GiB"), std::string::npos)
      << message;
  // No backtrace in what the client reads.
  EXPECT_EQ(message.find("Exception raised from"), std::string::npos) << message;
  EXPECT_TRUE(RunStereo(**pipeline, false).ok());
}

TEST(DeviceMemoryGuardTest, TheVfmStageIsGuardedToo) {
  Failures stereo_failures, vfm_failures;
  PipelineEngines engines;
  engines.stereo = GuardDeviceMemory(std::make_unique<ThrowingStereoFactory>(&stereo_failures));
  engines.vfm = GuardDeviceMemory(std::make_unique<ThrowingMonoFactory>(&vfm_failures));
  auto pipeline = DepthPipeline::Create(PipelineOptions{}, std::move(engines), nullptr);
  ASSERT_TRUE(pipeline.ok()) << pipeline.status();
  vfm_failures.failing = 1;
  const absl::Status oom = RunStereo(**pipeline, true);
  ASSERT_EQ(oom.code(), absl::StatusCode::kResourceExhausted) << oom;
  EXPECT_NE(oom.message().find("2 64x48 image(s) for the VFM (memory admission had no estimate)"),
            absl::string_view::npos)
      << oom;
  EXPECT_TRUE(RunStereo(**pipeline, true).ok());
}

TEST(DeviceMemoryGuardTest, OtherErrorsPassUnchanged) {
  class Failing final : public StereoEngine {
   public:
    absl::StatusOr<std::vector<StereoOutput>> Run(absl::Span<const StereoInput* const>) override {
      return absl::InvalidArgumentError("vol_downsample: too large");
    }
  };
  class FailingFactory final : public StereoEngineFactory {
   public:
    absl::StatusOr<std::unique_ptr<StereoEngine>> CreateInstance() override {
      return std::make_unique<Failing>();
    }
    EngineIdentity Identity() const override { return {"failing", "test"}; }
    bool NeedsMono() const override { return false; }
  };
  std::unique_ptr<StereoEngineFactory> guarded =
      GuardDeviceMemory(std::make_unique<FailingFactory>());
  EXPECT_EQ(guarded->Identity().engine, "failing");
  auto engine = guarded->CreateInstance();
  ASSERT_TRUE(engine.ok());
  StereoInput in;
  in.left_rgb = cv::Mat(4, 4, CV_8UC3);
  const StereoInput* batch[] = {&in};
  EXPECT_EQ((*engine)->Run(batch).status(), absl::InvalidArgumentError("vol_downsample: too large"));
}

}  // namespace
}  // namespace depth::server
