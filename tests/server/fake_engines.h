// Deterministic engines for server tests: cheap maps computed from the input,
// a gate that can hold their batches, and a record of every batch.
#ifndef DEPTH_TESTS_SERVER_FAKE_ENGINES_H_
#define DEPTH_TESTS_SERVER_FAKE_ENGINES_H_

#include <atomic>
#include <memory>
#include <vector>

#include <opencv2/core.hpp>
#include <opencv2/imgproc.hpp>

#include "absl/base/thread_annotations.h"
#include "absl/synchronization/mutex.h"
#include "server/engine_api/engine.h"

namespace depth::server::testing {

// Holds the engines' batches while a test keeps it closed, so that a test
// orders events by what has happened instead of by how long things take:
// close it, start the call that will occupy the worker, AwaitArrivals(1),
// do what must happen while the worker is busy, then open it. Open by
// default, so that warm-up and tests that never close it pass straight on.
class Gate {
 public:
  void Close() {
    absl::MutexLock lock(&mu_);
    open_ = false;
  }

  void Open() {
    absl::MutexLock lock(&mu_);
    open_ = true;
  }

  // Blocks until `n` batches are waiting at the closed gate.
  void AwaitArrivals(int n) {
    absl::MutexLock lock(&mu_);
    const auto arrived = [this, n]() ABSL_EXCLUSIVE_LOCKS_REQUIRED(mu_) { return waiting_ >= n; };
    mu_.Await(absl::Condition(&arrived));
  }

  // Called by the engines at the start of each batch: blocks while closed.
  void Pass() {
    absl::MutexLock lock(&mu_);
    ++waiting_;
    mu_.Await(absl::Condition(&open_));
    --waiting_;
  }

 private:
  absl::Mutex mu_;
  bool open_ ABSL_GUARDED_BY(mu_) = true;
  int waiting_ ABSL_GUARDED_BY(mu_) = 0;
};

struct FakeEngineLog {
  absl::Mutex mu;
  std::vector<size_t> batch_sizes ABSL_GUARDED_BY(mu);
  std::atomic<int> items{0};
  std::atomic<int> warm_items{0};  // stereo inputs given an initial disparity
  Gate gate;

  size_t batches() {
    absl::MutexLock lock(&mu);
    return batch_sizes.size();
  }
};

// Waits at the gate, then records the batch: items counts what was computed.
inline void RecordBatch(FakeEngineLog* log, size_t size) {
  log->gate.Pass();
  {
    absl::MutexLock lock(&log->mu);
    log->batch_sizes.push_back(size);
  }
  log->items += int(size);
}

// Gray level of the left view / 8 as disparity, and of the mono map when given.
// Like the network, it keeps its state at 1/4 size (disparity_low) and
// refuses a warm start of another size.
class FakeStereoEngine final : public StereoEngine {
 public:
  explicit FakeStereoEngine(FakeEngineLog* log) : log_(log) {}
  absl::StatusOr<std::vector<StereoOutput>> Run(
      absl::Span<const StereoInput* const> batch) override {
    RecordBatch(log_, batch.size());
    std::vector<StereoOutput> out;
    for (const StereoInput* in : batch) {
      StereoOutput o;
      const cv::Size low((in->left_rgb.cols + 3) / 4, (in->left_rgb.rows + 3) / 4);
      if (!in->initial_disparity_low.empty()) {
        if (in->initial_disparity_low.size() != low) {
          return absl::InvalidArgumentError("initial_disparity_low: wrong size");
        }
        ++log_->warm_items;
      }
      cv::Mat gray;
      cv::cvtColor(in->left_rgb, gray, cv::COLOR_RGB2GRAY);
      gray.convertTo(o.disparity, CV_32F, 1.0 / 8);
      cv::resize(o.disparity, o.disparity_low, low, 0, 0, cv::INTER_AREA);
      o.confidence = cv::Mat(gray.size(), CV_32F, cv::Scalar(0.75));
      if (!in->mono_left.empty()) {
        o.scaled_mono_left = in->mono_left * 4;
        o.scaled_mono_right = in->mono_right * 4;
      }
      o.iterations_run = in->iterations;
      out.push_back(std::move(o));
    }
    return out;
  }

 private:
  FakeEngineLog* log_;
};

class FakeStereoFactory final : public StereoEngineFactory {
 public:
  FakeStereoFactory(FakeEngineLog* log, bool needs_mono) : log_(log), needs_mono_(needs_mono) {}
  absl::StatusOr<std::unique_ptr<StereoEngine>> CreateInstance() override {
    return std::make_unique<FakeStereoEngine>(log_);
  }
  EngineIdentity Identity() const override { return {"fake_stereo", "test"}; }
  bool NeedsMono() const override { return needs_mono_; }

 private:
  FakeEngineLog* log_;
  bool needs_mono_;
};

// Raw mono = gray level (0..255), so normalisation is visible.
class FakeMonoEngine final : public MonoEngine {
 public:
  explicit FakeMonoEngine(FakeEngineLog* log) : log_(log) {}
  absl::StatusOr<std::vector<cv::Mat>> Run(absl::Span<const cv::Mat* const> images) override {
    RecordBatch(log_, images.size());
    std::vector<cv::Mat> out;
    for (const cv::Mat* image : images) {
      cv::Mat gray, f;
      cv::cvtColor(*image, gray, cv::COLOR_RGB2GRAY);
      gray.convertTo(f, CV_32F);
      out.push_back(f);
    }
    return out;
  }

 private:
  FakeEngineLog* log_;
};

class FakeMonoFactory final : public MonoEngineFactory {
 public:
  explicit FakeMonoFactory(FakeEngineLog* log) : log_(log) {}
  absl::StatusOr<std::unique_ptr<MonoEngine>> CreateInstance() override {
    return std::make_unique<FakeMonoEngine>(log_);
  }
  EngineIdentity Identity() const override { return {"fake_mono", "test"}; }

 private:
  FakeEngineLog* log_;
};

}  // namespace depth::server::testing

#endif  // DEPTH_TESTS_SERVER_FAKE_ENGINES_H_
