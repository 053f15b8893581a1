#include "server/scheduling/depth_pipeline.h"

#include <algorithm>
#include <cmath>
#include <limits>
#include <utility>

#include <opencv2/core.hpp>
#include <opencv2/imgproc.hpp>

#include "absl/strings/str_cat.h"
#include "absl/strings/str_format.h"

namespace depth::server {
namespace {

std::string SizeKey(const cv::Mat& image) { return absl::StrCat(image.cols, "x", image.rows); }

// One warm-up computation and its memory estimate.
template <typename In>
struct WarmUpRun {
  In input;
  int64_t memory_bytes = 0;
};

// Runs each of `runs` through `runner` on its own, holding its estimate in
// `memory` (may be null) as a batch would: the workers of a pool warm up at
// once. The first error names the pool.
template <typename Runner, typename In>
absl::Status WarmUpRunner(Runner& runner, const std::string& pool,
                          const std::vector<WarmUpRun<In>>& runs, MemoryBudget* memory) {
  for (const WarmUpRun<In>& run : runs) {
    MemoryReservation reservation;
    if (memory != nullptr) reservation = memory->Reserve(run.memory_bytes);
    auto out = runner.Run({&run.input});
    if (!out.ok()) {
      return absl::Status(out.status().code(),
                          absl::StrCat(pool, " warm-up failed: ", out.status().message()));
    }
  }
  return absl::OkStatus();
}

// A random colour pair of `size`, both views the same.
cv::Mat RandomImage(cv::Size size) {
  cv::Mat image(size, CV_8UC3);
  cv::randu(image, 0, 255);
  return image;
}

// A horizontal ramp in [0, 1]: mono maps shaped like a VFM's.
cv::Mat RampMap(cv::Size size) {
  cv::Mat ramp(size, CV_32F);
  for (int x = 0; x < ramp.cols; ++x) {
    ramp.col(x).setTo(size.width > 1 ? float(x) / float(size.width - 1) : 0.f);
  }
  return ramp;
}

std::vector<WarmUpRun<StereoInput>> StereoWarmUps(const std::vector<cv::Size>& sizes,
                                                  int iterations, bool needs_mono) {
  std::vector<WarmUpRun<StereoInput>> runs;
  for (const cv::Size& size : sizes) {
    StereoInput in;
    in.left_rgb = RandomImage(size);
    in.right_rgb = in.left_rgb.clone();
    if (needs_mono) {
      in.mono_left = RampMap(size);
      in.mono_right = in.mono_left.clone();
    }
    in.iterations = iterations;
    in.min_iterations = iterations;
    runs.push_back({std::move(in), 0});
  }
  return runs;
}

// A pool whose workers each wrap one engine instance of `factory` in a Runner
// and run it on `warm_ups` before taking work.
template <typename Pool, typename Runner, typename Factory>
absl::StatusOr<std::unique_ptr<Pool>> CreateEnginePool(const WorkerPoolOptions& options,
                                                       Factory* factory,
                                                       std::vector<WarmUpRun<StereoInput>> warm_ups,
                                                       PoolObserver* observer) {
  const int threads = options.threads_per_worker;
  return Pool::Create(
      options,
      [factory, threads, name = options.name, memory = options.memory,
       warm_ups = std::move(warm_ups)](int) -> absl::StatusOr<std::unique_ptr<typename Pool::Runner>> {
        factory->InitWorkerThread(threads);
        auto engine = factory->CreateInstance();
        if (!engine.ok()) return engine.status();
        auto runner = std::make_unique<Runner>(std::move(*engine));
        if (absl::Status s = WarmUpRunner(*runner, name, warm_ups, memory); !s.ok()) return s;
        return runner;
      },
      observer);
}

// Scales tried by allow_downscale are multiples of this.
constexpr double kScaleStep = 0.01;

}  // namespace

cv::Size ScaledSize(cv::Size full, double scale) {
  if (!(scale > 1)) return full;
  // nearbyint rounds halves to even in the default rounding mode.
  return cv::Size(std::max(1, int(std::nearbyint(full.width / scale))),
                  std::max(1, int(std::nearbyint(full.height / scale))));
}

void RestoreFullSize(StereoJobResult* result) {
  const cv::Size size = result->full_size;
  // Maps in pixels scale with the image.
  const double s = result->inference_scale;
  StereoOutput& o = result->output;
  for (auto [map, factor] : {std::pair{&o.disparity, s}, {&o.disparity_right, s},
                             {&o.scaled_mono_left, s}, {&o.scaled_mono_right, s},
                             {&o.confidence, 1.0}, {&o.stereo_confidence, 1.0},
                             {&result->mono_left, 1.0}, {&result->mono_right, 1.0}}) {
    if (!map->empty() && map->size() != size) *map = ResizeMap(*map, size, factor);
  }
}

cv::Mat ResizeMap(const cv::Mat& map, cv::Size size, double factor) {
  if (map.empty()) return map;
  cv::Mat out;
  if (map.size() == size) {
    out = map.clone();
  } else {
    cv::resize(map, out, size, 0, 0, cv::INTER_LINEAR);
  }
  if (factor != 1) out *= factor;
  return out;
}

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
    const PipelineOptions& options, PipelineEngines engines, PoolObserver* observer) {
  if (engines.stereo == nullptr) return absl::InvalidArgumentError("a stereo engine is required");
  if (engines.vfm == nullptr && engines.estimate_mono != nullptr) {
    return absl::InvalidArgumentError("estimate_mono runs on the VFM workers: give a vfm too");
  }
  const Clock& clock = options.clock ? *options.clock : RealClock::Get();
  std::unique_ptr<DepthPipeline> pipeline(new DepthPipeline(
      clock, std::move(engines), options.shared_memory,
      options.shared_memory ? 0 : options.memory_budget_bytes));
  WorkerPoolOptions stereo_pool_options = options.stereo_pool;
  WorkerPoolOptions vfm_pool_options = options.vfm_pool;
  stereo_pool_options.clock = vfm_pool_options.clock = &clock;
  if (pipeline->memory_.limited()) {
    stereo_pool_options.memory = vfm_pool_options.memory = &pipeline->memory_;
  }
  absl::StatusOr<std::vector<cv::Size>> warm_up_sizes = pipeline->WarmUpSizes(options.warm_up);
  if (!warm_up_sizes.ok()) return warm_up_sizes.status();
  std::vector<WarmUpRun<StereoInput>> stereo_warm_ups = StereoWarmUps(
      *warm_up_sizes, options.warm_up.iterations, pipeline->engines_.stereo->NeedsMono());
  for (WarmUpRun<StereoInput>& run : stereo_warm_ups) {
    run.memory_bytes = pipeline->StereoBytes(run.input.left_rgb.cols, run.input.left_rgb.rows,
                                             run.input);
  }
  auto stereo_pool = CreateEnginePool<StereoPool, StereoRunner>(
      stereo_pool_options, pipeline->engines_.stereo.get(), std::move(stereo_warm_ups), observer);
  if (!stereo_pool.ok()) return stereo_pool.status();
  pipeline->stereo_pool_ = std::move(*stereo_pool);

  if (MonoEngineFactory* vfm = pipeline->engines_.vfm.get()) {
    MonoEngineFactory* estimate_mono = pipeline->engines_.estimate_mono.get();
    const int threads = vfm_pool_options.threads_per_worker;
    // Pairs as stereo jobs send them, and single images for SubmitMono's own
    // model when there is one.
    std::vector<WarmUpRun<VfmInput>> warm_ups;
    for (const cv::Size& size : *warm_up_sizes) {
      const cv::Mat image = RandomImage(size);
      warm_ups.push_back({VfmInput{{image, image.clone()}, false},
                          pipeline->VfmBytes(size.width, size.height, 2)});
      if (estimate_mono != nullptr) {
        warm_ups.push_back(
            {VfmInput{{image}, true}, pipeline->VfmBytes(size.width, size.height, 1)});
      }
    }
    auto vfm_pool = VfmPool::Create(
        vfm_pool_options,
        [vfm, estimate_mono, threads, name = vfm_pool_options.name,
         memory = vfm_pool_options.memory,
         warm_ups = std::move(warm_ups)](int) -> absl::StatusOr<std::unique_ptr<VfmPool::Runner>> {
          vfm->InitWorkerThread(threads);
          auto engine = vfm->CreateInstance();
          if (!engine.ok()) return engine.status();
          std::unique_ptr<MonoEngine> mono;
          if (estimate_mono != nullptr) {
            auto instance = estimate_mono->CreateInstance();
            if (!instance.ok()) return instance.status();
            mono = std::move(*instance);
          }
          auto runner = std::make_unique<VfmRunner>(std::move(*engine), std::move(mono));
          if (absl::Status s = WarmUpRunner(*runner, name, warm_ups, memory); !s.ok()) return s;
          return runner;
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

absl::StatusOr<std::vector<cv::Size>> DepthPipeline::WarmUpSizes(
    const WarmUpOptions& warm_up) const {
  if (!warm_up.sizes.empty() && warm_up.iterations < 1) {
    return absl::InvalidArgumentError("warm-up iterations must be >= 1");
  }
  std::vector<cv::Size> sizes;
  for (const cv::Size& size : warm_up.sizes) {
    if (size.width < 1 || size.height < 1) {
      return absl::InvalidArgumentError(
          absl::StrCat("warm-up size ", size.width, "x", size.height, " is empty"));
    }
    // What a request of this size runs at when it may be downscaled.
    StereoJob job;
    job.input.left_rgb = cv::Mat(size, CV_8UC3);
    job.allow_downscale = true;
    absl::StatusOr<double> scale = ChooseScale(job, NeedsVfm(job));
    if (!scale.ok()) {
      return absl::InvalidArgumentError(absl::StrCat("warm-up size ", size.width, "x",
                                                     size.height, ": ", scale.status().message()));
    }
    sizes.push_back(ScaledSize(size, *scale));
  }
  return sizes;
}

int64_t DepthPipeline::StereoBytes(int width, int height, const StereoInput& options) const {
  return engines_.stereo->EstimatePeakBytes(width, height, 1, options).value_or(0);
}

int64_t DepthPipeline::VfmBytes(int width, int height, int images) const {
  if (engines_.vfm == nullptr) return 0;
  return engines_.vfm->EstimatePeakBytes(width, height, images).value_or(0);
}

bool DepthPipeline::StagesFit(int width, int height, const StereoInput& options,
                              bool runs_vfm) const {
  return memory_.Fits(StereoBytes(width, height, options)) &&
         (!runs_vfm || memory_.Fits(VfmBytes(width, height, 2)));
}

LargestFit DepthPipeline::LargestFullScale(int aspect_width, int aspect_height,
                                           const StereoInput& options) const {
  if (!memory_.limited()) return {};
  const bool runs_vfm = engines_.stereo->NeedsMono() && has_vfm();
  return LargestSizeWithin(memory_.capacity(), aspect_width, aspect_height,
                           [&](int width, int height) -> int64_t {
                             return StagesFit(width, height, options, runs_vfm)
                                        ? 0
                                        : std::numeric_limits<int64_t>::max();
                           });
}

absl::StatusOr<double> DepthPipeline::ChooseScale(const StereoJob& job, bool runs_vfm) const {
  const cv::Size full = job.input.left_rgb.size();
  const double requested = std::max(1.0, double(job.inference_scale));
  const auto fits = [&](double scale) {
    const cv::Size size = ScaledSize(full, scale);
    return StagesFit(size.width, size.height, job.input, runs_vfm);
  };
  if (fits(requested)) return requested;
  // The smallest fitting scale on the kScaleStep grid: estimates only shrink
  // with the scale, so double, then bisect, up to the scale that leaves one
  // pixel on the longer side.
  const double largest = std::max(requested, double(std::max(full.width, full.height)));
  const auto scale_of = [&](int64_t steps) {
    return std::min(largest, requested + double(steps) * kScaleStep);
  };
  std::optional<double> smallest_fitting;
  int64_t lo = 0, hi = 1;
  while (scale_of(lo) < largest && !fits(scale_of(hi))) {
    lo = hi;
    hi *= 2;
  }
  if (fits(scale_of(hi))) {
    while (hi - lo > 1) {
      const int64_t mid = lo + (hi - lo) / 2;
      (fits(scale_of(mid)) ? hi : lo) = mid;
    }
    smallest_fitting = scale_of(hi);
  }
  if (job.allow_downscale && smallest_fitting) return *smallest_fitting;
  const cv::Size size = ScaledSize(full, requested);
  const int64_t stereo_bytes = StereoBytes(size.width, size.height, job.input);
  const int64_t vfm_bytes = runs_vfm ? VfmBytes(size.width, size.height, 2) : 0;
  const LargestFit largest_fit = LargestFullScale(full.width, full.height, job.input);
  std::string message = absl::StrCat(
      size.width, "x", size.height, " needs an estimated ", FormatBytes(stereo_bytes), " (",
      stereo_bytes, " bytes) for ", engines_.stereo->Identity().engine);
  if (runs_vfm) {
    absl::StrAppend(&message, " and ", FormatBytes(vfm_bytes), " (", vfm_bytes,
                    " bytes) for the VFM");
  }
  absl::StrAppend(&message, ", more than the server's memory budget of ",
                  FormatBytes(memory_.capacity()), " (", memory_.capacity(), " bytes); ");
  if (largest_fit.pixels() > 0) {
    absl::StrAppend(&message, "the largest pair of this aspect that fits at full scale is ",
                    largest_fit.width, "x", largest_fit.height, " (", largest_fit.pixels(),
                    " pixels)");
  } else {
    absl::StrAppend(&message, "no pair of this aspect fits at full scale");
  }
  if (smallest_fitting) {
    absl::StrAppend(&message, "; send a smaller pair, set options.allow_downscale, or ask for "
                              "options.inference_scale >= ",
                    absl::StrFormat("%.2f", *smallest_fitting));
  }
  return absl::ResourceExhaustedError(message);
}

bool DepthPipeline::NeedsVfm(const StereoJob& job) const {
  return job.input.mono_left.empty() &&
         (engines_.stereo->NeedsMono() || (job.want_mono && has_vfm()));
}

absl::StatusOr<double> DepthPipeline::InferenceScale(const StereoJob& job) const {
  return ChooseScale(job, NeedsVfm(job));
}

absl::Status DepthPipeline::SubmitStereo(StereoJob job,
                                         std::function<void(absl::StatusOr<StereoJobResult>)> done) {
  const bool needs_vfm = NeedsVfm(job);
  if (needs_vfm && !has_vfm()) {
    return absl::FailedPreconditionError(
        "this server has no monocular model (start it with --vfm_weights or --vfm_torchscript): "
        "send mono_left and mono_right with the request");
  }
  absl::StatusOr<double> scale = ChooseScale(job, needs_vfm);
  if (!scale.ok()) return scale.status();
  const cv::Size full_size = job.input.left_rgb.size();
  StereoJobResult partial;
  partial.inference_scale = float(*scale);
  partial.full_size = full_size;
  // The response's mono maps are the client's own, at full size.
  partial.mono_left = job.input.mono_left;
  partial.mono_right = job.input.mono_right;
  const cv::Size size = ScaledSize(full_size, *scale);
  if (size != full_size) {
    for (cv::Mat* image : {&job.input.left_rgb, &job.input.right_rgb}) {
      cv::Mat resized;
      cv::resize(*image, resized, size, 0, 0, cv::INTER_LINEAR);
      *image = std::move(resized);
    }
    job.input.mono_left = ResizeMap(job.input.mono_left, size);
    job.input.mono_right = ResizeMap(job.input.mono_right, size);
  }
  if (!needs_vfm) {
    return SubmitStereoStage(std::move(job), std::move(partial), std::move(done));
  }
  VfmPool::Item item;
  item.input.images = {job.vfm_left_rgb.empty() ? job.input.left_rgb : job.vfm_left_rgb,
                       job.vfm_right_rgb.empty() ? job.input.right_rgb : job.vfm_right_rgb};
  item.batch_key = SizeKey(job.input.left_rgb);
  item.memory_bytes = VfmBytes(size.width, size.height, 2);
  item.deadline = job.deadline;
  item.is_cancelled = job.is_cancelled;
  item.flow = job.flow;
  item.done = [this, job = std::move(job), partial = std::move(partial),
               done = std::move(done)](absl::StatusOr<VfmOutput> raw,
                                       const ItemTiming& timing) mutable {
    if (!raw.ok()) {
      done(raw.status());
      return;
    }
    std::vector<cv::Mat> mono = NormalizeJointly(*raw);
    partial.queue_ms = timing.queue_ms;
    partial.vfm_ms = timing.compute_ms;
    partial.mono_left = mono[0];
    partial.mono_right = mono[1];
    if (engines_.stereo->NeedsMono()) {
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
  item.memory_bytes = StereoBytes(job.input.left_rgb.cols, job.input.left_rgb.rows, job.input);
  if (job.input.deadline != absl::InfiniteFuture()) {
    // Refuse at once what the estimate says cannot finish in time.
    const int minimum = std::min(job.input.iterations, job.input.min_iterations);
    const std::optional<absl::Duration> needed = engines_.stereo->EstimateCompute(
        job.input.left_rgb.cols, job.input.left_rgb.rows, 1, minimum, job.input);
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
  item.flow = std::move(job.flow);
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

absl::Status DepthPipeline::SubmitMono(MonoJob job,
                                       std::function<void(absl::StatusOr<MonoJobResult>)> done) {
  const cv::Mat& image_rgb = job.image_rgb;
  if (!has_vfm()) {
    return absl::FailedPreconditionError(
        "this server has no monocular model: start it with --vfm_weights or --vfm_torchscript");
  }
  const int64_t bytes = VfmBytes(image_rgb.cols, image_rgb.rows, 1);
  if (!memory_.Fits(bytes)) {
    return absl::ResourceExhaustedError(absl::StrCat(
        image_rgb.cols, "x", image_rgb.rows, " needs an estimated ", FormatBytes(bytes), " (",
        bytes, " bytes) for the VFM, more than the server's memory budget of ",
        FormatBytes(memory_.capacity()), " (", memory_.capacity(), " bytes)"));
  }
  VfmPool::Item item;
  item.batch_key = absl::StrCat(SizeKey(image_rgb), "/mono");
  item.memory_bytes = bytes;
  item.input.images = {std::move(job.image_rgb)};
  item.input.estimate_mono = true;
  item.deadline = job.deadline;
  item.is_cancelled = std::move(job.is_cancelled);
  item.flow = std::move(job.flow);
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
