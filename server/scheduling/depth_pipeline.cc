#include "server/scheduling/depth_pipeline.h"

#include <algorithm>
#include <limits>
#include <utility>

#include <opencv2/core.hpp>

#include "absl/strings/str_cat.h"

namespace depth::server {
namespace {

std::string SizeKey(const cv::Mat& image) { return absl::StrCat(image.cols, "x", image.rows); }

// A pool whose workers each wrap one engine instance of `factory` in a Runner.
template <typename Pool, typename Runner, typename Factory>
absl::StatusOr<std::unique_ptr<Pool>> CreateEnginePool(const WorkerPoolOptions& options,
                                                       Factory* factory,
                                                       PoolObserver* observer) {
  const int threads = options.threads_per_worker;
  return Pool::Create(
      options,
      [factory, threads](int) -> absl::StatusOr<std::unique_ptr<typename Pool::Runner>> {
        factory->InitWorkerThread(threads);
        auto engine = factory->CreateInstance();
        if (!engine.ok()) return engine.status();
        return std::make_unique<Runner>(std::move(*engine));
      },
      observer);
}

}  // namespace

std::vector<cv::Mat> NormalizeJointly(const std::vector<cv::Mat>& maps, float* min_out,
                                      float* max_out) {
  double lo = std::numeric_limits<double>::infinity();
  double hi = -lo;
  for (const cv::Mat& m : maps) {
    double mn, mx;
    cv::minMaxLoc(m, &mn, &mx);
    lo = std::min(lo, mn);
    hi = std::max(hi, mx);
  }
  if (min_out) *min_out = float(lo);
  if (max_out) *max_out = float(hi);
  std::vector<cv::Mat> out;
  out.reserve(maps.size());
  for (const cv::Mat& m : maps) {
    cv::Mat n;
    if (hi > lo) {
      // Float arithmetic as the reference: (m - min) / (max - min).
      cv::subtract(m, cv::Scalar(lo), n, cv::noArray(), CV_32F);
      cv::divide(n, cv::Scalar(float(hi - lo)), n);
    } else {
      n = cv::Mat::zeros(m.size(), CV_32F);
    }
    out.push_back(std::move(n));
  }
  return out;
}

class DepthPipeline::StereoRunner final : public BatchRunner<StereoInput, StereoOutput> {
 public:
  explicit StereoRunner(std::unique_ptr<StereoEngine> engine) : engine_(std::move(engine)) {}
  absl::StatusOr<std::vector<StereoOutput>> Run(const std::vector<const StereoInput*>& batch) override {
    return engine_->Run(batch);
  }

 private:
  std::unique_ptr<StereoEngine> engine_;
};

class DepthPipeline::VfmRunner final : public BatchRunner<VfmInput, VfmOutput> {
 public:
  // `estimate_mono` may be null: `engine` then serves SubmitMono too.
  VfmRunner(std::unique_ptr<MonoEngine> engine, std::unique_ptr<MonoEngine> estimate_mono)
      : engine_(std::move(engine)), estimate_mono_(std::move(estimate_mono)) {}
  // All images of the batch (both views of every pair) go in one engine call;
  // a batch holds SubmitMono images only or stereo pairs only (batch keys).
  absl::StatusOr<std::vector<VfmOutput>> Run(const std::vector<const VfmInput*>& batch) override {
    std::vector<const cv::Mat*> images;
    for (const VfmInput* in : batch) {
      for (const cv::Mat& image : in->images) images.push_back(&image);
    }
    MonoEngine& engine =
        batch.front()->estimate_mono && estimate_mono_ ? *estimate_mono_ : *engine_;
    absl::StatusOr<std::vector<cv::Mat>> raw = engine.Run(images);
    if (!raw.ok()) return raw.status();
    if (raw->size() != images.size()) return absl::InternalError("VFM returned a wrong map count");
    std::vector<VfmOutput> out;
    size_t next = 0;
    for (const VfmInput* in : batch) {
      VfmOutput maps(std::make_move_iterator(raw->begin() + next),
                     std::make_move_iterator(raw->begin() + next + in->images.size()));
      next += in->images.size();
      out.push_back(std::move(maps));
    }
    return out;
  }

 private:
  std::unique_ptr<MonoEngine> engine_;
  std::unique_ptr<MonoEngine> estimate_mono_;
};

absl::StatusOr<std::unique_ptr<DepthPipeline>> DepthPipeline::Create(
    const PipelineOptions& options, StereoEngineFactory* stereo, MonoEngineFactory* vfm,
    PoolObserver* observer, MonoEngineFactory* estimate_mono) {
  if (stereo == nullptr) return absl::InvalidArgumentError("a stereo engine is required");
  const Clock& clock = options.clock ? *options.clock : RealClock::Get();
  std::unique_ptr<DepthPipeline> pipeline(new DepthPipeline(clock, stereo));
  WorkerPoolOptions stereo_pool_options = options.stereo_pool;
  WorkerPoolOptions vfm_pool_options = options.vfm_pool;
  stereo_pool_options.clock = vfm_pool_options.clock = &clock;
  auto stereo_pool =
      CreateEnginePool<StereoPool, StereoRunner>(stereo_pool_options, stereo, observer);
  if (!stereo_pool.ok()) return stereo_pool.status();
  pipeline->stereo_pool_ = std::move(*stereo_pool);

  if (vfm != nullptr) {
    const int threads = vfm_pool_options.threads_per_worker;
    auto vfm_pool = VfmPool::Create(
        vfm_pool_options,
        [vfm, estimate_mono, threads](int) -> absl::StatusOr<std::unique_ptr<VfmPool::Runner>> {
          vfm->InitWorkerThread(threads);
          auto engine = vfm->CreateInstance();
          if (!engine.ok()) return engine.status();
          std::unique_ptr<MonoEngine> mono;
          if (estimate_mono != nullptr) {
            auto instance = estimate_mono->CreateInstance();
            if (!instance.ok()) return instance.status();
            mono = std::move(*instance);
          }
          return std::make_unique<VfmRunner>(std::move(*engine), std::move(mono));
        },
        observer);
    if (!vfm_pool.ok()) return vfm_pool.status();
    pipeline->vfm_pool_ = std::move(*vfm_pool);
  }
  return pipeline;
}

DepthPipeline::~DepthPipeline() { Shutdown(); }

void DepthPipeline::Shutdown() {
  if (vfm_pool_) vfm_pool_->Shutdown();
  if (stereo_pool_) stereo_pool_->Shutdown();
}

absl::Status DepthPipeline::SubmitStereo(StereoJob job,
                                         std::function<void(absl::StatusOr<StereoJobResult>)> done) {
  const bool has_client_mono = !job.input.mono_left.empty();
  const bool needs_vfm =
      !has_client_mono && (stereo_factory_->NeedsMono() || (job.want_mono && has_vfm()));
  if (!needs_vfm) {
    StereoJobResult partial;
    partial.mono_left = job.input.mono_left;
    partial.mono_right = job.input.mono_right;
    return SubmitStereoStage(std::move(job), std::move(partial), std::move(done));
  }
  if (!has_vfm()) {
    return absl::FailedPreconditionError(
        "this server has no monocular model (start it with --vfm_weights or --vfm_torchscript): "
        "send mono_left and mono_right with the request");
  }
  VfmPool::Item item;
  item.input.images = {job.vfm_left_rgb.empty() ? job.input.left_rgb : job.vfm_left_rgb,
                       job.vfm_right_rgb.empty() ? job.input.right_rgb : job.vfm_right_rgb};
  item.batch_key = SizeKey(job.input.left_rgb);
  item.deadline = job.deadline;
  item.is_cancelled = job.is_cancelled;
  item.done = [this, job = std::move(job), done = std::move(done)](
                  absl::StatusOr<VfmOutput> raw, const ItemTiming& timing) mutable {
    if (!raw.ok()) {
      done(raw.status());
      return;
    }
    std::vector<cv::Mat> mono = NormalizeJointly(*raw);
    StereoJobResult partial;
    partial.queue_ms = timing.queue_ms;
    partial.vfm_ms = timing.compute_ms;
    partial.mono_left = mono[0];
    partial.mono_right = mono[1];
    if (stereo_factory_->NeedsMono()) {
      job.input.mono_left = mono[0];
      job.input.mono_right = mono[1];
    }
    auto shared_done = std::make_shared<decltype(done)>(std::move(done));
    absl::Status s = SubmitStereoStage(std::move(job), std::move(partial),
                                       [shared_done](absl::StatusOr<StereoJobResult> r) {
                                         (*shared_done)(std::move(r));
                                       });
    if (!s.ok()) (*shared_done)(std::move(s));
  };
  return vfm_pool_->Submit(std::move(item));
}

absl::Status DepthPipeline::SubmitStereoStage(
    StereoJob job, StereoJobResult partial,
    std::function<void(absl::StatusOr<StereoJobResult>)> done) {
  StereoPool::Item item;
  if (job.input.deadline != absl::InfiniteFuture()) {
    // Refuse at once what the estimate says cannot finish in time.
    const int minimum = std::min(job.input.iterations, job.input.min_iterations);
    const std::optional<absl::Duration> needed = stereo_factory_->EstimateCompute(
        job.input.left_rgb.cols, job.input.left_rgb.rows, 1, minimum);
    if (needed) {
      const absl::Duration left = job.input.deadline - clock_.Now();
      if (*needed > left) {
        return absl::DeadlineExceededError(absl::StrCat(
            "the latency budget leaves ", absl::FormatDuration(left), " but ", minimum,
            " iterations take an estimated ", absl::FormatDuration(*needed)));
      }
      item.min_compute = *needed;
    }
  }
  // Everything that changes how a batch runs separates batches.
  item.batch_key = absl::StrCat(SizeKey(job.input.left_rgb), "/c", job.input.left_rgb.type(), "/i",
                                job.input.iterations, "/d", job.input.max_disparity, "/v",
                                job.input.vol_downsample, job.input.want_right_view ? "/lr" : "",
                                job.input.initial_disparity_low.empty() ? "" : "/warm");
  item.input = std::move(job.input);
  item.deadline = job.deadline;
  item.is_cancelled = std::move(job.is_cancelled);
  item.done = [partial = std::move(partial), done = std::move(done)](
                  absl::StatusOr<StereoOutput> out, const ItemTiming& timing) mutable {
    if (!out.ok()) {
      done(out.status());
      return;
    }
    partial.output = std::move(*out);
    partial.queue_ms += timing.queue_ms;
    partial.stereo_ms = timing.compute_ms;
    done(std::move(partial));
  };
  return stereo_pool_->Submit(std::move(item));
}

absl::Status DepthPipeline::SubmitMono(cv::Mat image_rgb, absl::Time deadline,
                                       std::function<bool()> is_cancelled,
                                       std::function<void(absl::StatusOr<MonoJobResult>)> done) {
  if (!has_vfm()) {
    return absl::FailedPreconditionError(
        "this server has no monocular model: start it with --vfm_weights or --vfm_torchscript");
  }
  VfmPool::Item item;
  item.batch_key = absl::StrCat(SizeKey(image_rgb), "/mono");
  item.input.images = {std::move(image_rgb)};
  item.input.estimate_mono = true;
  item.deadline = deadline;
  item.is_cancelled = std::move(is_cancelled);
  item.done = [done = std::move(done)](absl::StatusOr<VfmOutput> raw, const ItemTiming& timing) {
    if (!raw.ok()) {
      done(raw.status());
      return;
    }
    MonoJobResult result;
    result.mono = NormalizeJointly(*raw, &result.raw_min, &result.raw_max)[0];
    result.queue_ms = timing.queue_ms;
    result.vfm_ms = timing.compute_ms;
    done(std::move(result));
  };
  return vfm_pool_->Submit(std::move(item));
}

}  // namespace depth::server
