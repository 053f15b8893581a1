#include "server/engines/device_memory_guard.h"

#include <optional>
#include <string>
#include <utility>
#include <vector>

#include <c10/util/Exception.h>

#include "absl/strings/str_cat.h"
#include "absl/strings/str_format.h"
#include "server/engines/device_memory.h"

namespace depth::server {
namespace {

absl::Status OutOfDeviceMemory(const c10::OutOfMemoryError& error, const std::string& batch,
                               std::optional<int64_t> estimate_bytes) {
  ReleaseCachedDeviceMemory();
  const std::string estimate =
      estimate_bytes ? absl::StrFormat("memory admission estimated %.1f MiB (%d bytes)",
                                       double(*estimate_bytes) / (1 << 20), *estimate_bytes)
                     : std::string("memory admission had no estimate");
  return absl::ResourceExhaustedError(absl::StrCat(
      "out of device memory computing ", batch, " (", estimate,
      "); its cached blocks were released: retry, send a smaller pair, or lower --max_memory_mb / "
      "--max_batch_size: ",
      error.what_without_backtrace()));
}

class GuardedStereoEngine final : public StereoEngine {
 public:
  GuardedStereoEngine(std::unique_ptr<StereoEngine> engine, const StereoEngineFactory& factory)
      : engine_(std::move(engine)), factory_(factory) {}
  absl::StatusOr<std::vector<StereoOutput>> Run(
      absl::Span<const StereoInput* const> batch) override {
    try {
      return engine_->Run(batch);
    } catch (const c10::OutOfMemoryError& e) {
      const cv::Mat& left = batch.front()->left_rgb;
      return OutOfDeviceMemory(
          e, absl::StrCat("a batch of ", batch.size(), " ", left.cols, "x", left.rows, " pair(s)"),
          factory_.EstimatePeakBytes(left.cols, left.rows, int(batch.size()), *batch.front()));
    }
  }

 private:
  std::unique_ptr<StereoEngine> engine_;
  const StereoEngineFactory& factory_;
};

class GuardedStereoFactory final : public StereoEngineFactory {
 public:
  explicit GuardedStereoFactory(std::unique_ptr<StereoEngineFactory> factory)
      : factory_(std::move(factory)) {}
  absl::StatusOr<std::unique_ptr<StereoEngine>> CreateInstance() override {
    absl::StatusOr<std::unique_ptr<StereoEngine>> engine = factory_->CreateInstance();
    if (!engine.ok()) return engine.status();
    return std::make_unique<GuardedStereoEngine>(*std::move(engine), *factory_);
  }
  EngineIdentity Identity() const override { return factory_->Identity(); }
  ComputeDevice Device() const override { return factory_->Device(); }
  bool NeedsMono() const override { return factory_->NeedsMono(); }
  void InitWorkerThread(int threads_per_worker) const override {
    factory_->InitWorkerThread(threads_per_worker);
  }
  std::optional<absl::Duration> EstimateCompute(int width, int height, int batch, int iterations,
                                                const StereoInput& options) const override {
    return factory_->EstimateCompute(width, height, batch, iterations, options);
  }
  std::optional<int64_t> EstimatePeakBytes(int width, int height, int batch,
                                           const StereoInput& options) const override {
    return factory_->EstimatePeakBytes(width, height, batch, options);
  }
  std::optional<int64_t> DeviceMemoryForBatches() const override {
    return factory_->DeviceMemoryForBatches();
  }

 private:
  std::unique_ptr<StereoEngineFactory> factory_;
};

class GuardedMonoEngine final : public MonoEngine {
 public:
  GuardedMonoEngine(std::unique_ptr<MonoEngine> engine, const MonoEngineFactory& factory)
      : engine_(std::move(engine)), factory_(factory) {}
  absl::StatusOr<std::vector<cv::Mat>> Run(absl::Span<const cv::Mat* const> images) override {
    try {
      return engine_->Run(images);
    } catch (const c10::OutOfMemoryError& e) {
      const cv::Mat& image = *images.front();
      return OutOfDeviceMemory(
          e,
          absl::StrCat(images.size(), " ", image.cols, "x", image.rows, " image(s) for the VFM"),
          factory_.EstimatePeakBytes(image.cols, image.rows, int(images.size())));
    }
  }

 private:
  std::unique_ptr<MonoEngine> engine_;
  const MonoEngineFactory& factory_;
};

class GuardedMonoFactory final : public MonoEngineFactory {
 public:
  explicit GuardedMonoFactory(std::unique_ptr<MonoEngineFactory> factory)
      : factory_(std::move(factory)) {}
  absl::StatusOr<std::unique_ptr<MonoEngine>> CreateInstance() override {
    absl::StatusOr<std::unique_ptr<MonoEngine>> engine = factory_->CreateInstance();
    if (!engine.ok()) return engine.status();
    return std::make_unique<GuardedMonoEngine>(*std::move(engine), *factory_);
  }
  EngineIdentity Identity() const override { return factory_->Identity(); }
  void InitWorkerThread(int threads_per_worker) const override {
    factory_->InitWorkerThread(threads_per_worker);
  }
  std::optional<int64_t> EstimatePeakBytes(int width, int height, int images) const override {
    return factory_->EstimatePeakBytes(width, height, images);
  }
  std::optional<int64_t> DeviceMemoryForBatches() const override {
    return factory_->DeviceMemoryForBatches();
  }

 private:
  std::unique_ptr<MonoEngineFactory> factory_;
};

}  // namespace

std::unique_ptr<StereoEngineFactory> GuardDeviceMemory(
    std::unique_ptr<StereoEngineFactory> factory) {
  return std::make_unique<GuardedStereoFactory>(std::move(factory));
}

std::unique_ptr<MonoEngineFactory> GuardDeviceMemory(std::unique_ptr<MonoEngineFactory> factory) {
  return std::make_unique<GuardedMonoFactory>(std::move(factory));
}

}  // namespace depth::server
