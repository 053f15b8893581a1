// The two-stage execution of the service: a VFM pool (monocular maps) feeding
// a stereo pool. A stereo job that needs mono maps and has none from the
// client passes VFM pool -> stereo pool, so while the stereo workers compute
// one batch the VFM workers compute the next. Mono jobs use the VFM pool alone.
//
// Submit* never block: they return UNAVAILABLE when a queue is full (retry),
// FAILED_PRECONDITION when the job needs a model this server has not loaded,
// RESOURCE_EXHAUSTED when a stage's estimated memory (the engines'
// EstimatePeakBytes) exceeds the memory budget at every allowed scale.
//
// Memory admission: each stage of a job reserves its estimate in one budget
// shared by both pools while it computes (worker_pool.h: waits in arrival
// order, batches cut to the budget). A stereo job runs at its
// inference_scale s (>= 1): the pair is resized to round(W/s) x round(H/s)
// with bilinear interpolation (cv::resize INTER_LINEAR, as the reference's
// demo), before the VFM (the reference's test script runs its VFM on the
// resized images), client mono maps likewise (bilinear, align_corners=false:
// what INTER_LINEAR computes on floats); the outputs come back to W x H with
// INTER_LINEAR, disparities and scaled mono maps times s. With
// allow_downscale a job too large for the budget runs at the smallest scale
// (steps of 0.01) at which both its stages fit.
// When they return OK, `done` is called exactly once, on a worker thread: it
// must only hand the result on (the service completes responses on its
// executor), so a stereo result comes at the size the network ran at, and
// RestoreFullSize brings it back to the request's.
//
// Ownership: the pipeline owns its engines (PipelineEngines) and outlives
// every worker that uses them.
#ifndef DEPTH_SERVER_SCHEDULING_DEPTH_PIPELINE_H_
#define DEPTH_SERVER_SCHEDULING_DEPTH_PIPELINE_H_

#include <functional>
#include <memory>
#include <utility>
#include <vector>

#include <opencv2/core/mat.hpp>

#include "absl/status/statusor.h"
#include "absl/time/time.h"
#include "server/engine_api/engine.h"
#include "server/base/clock.h"
#include "server/scheduling/flow.h"
#include "server/scheduling/largest_fit.h"
#include "server/scheduling/memory_budget.h"
#include "server/scheduling/worker_pool.h"

namespace depth::server {

struct StereoJob {
  // Mono maps in `input` are the client's when present.
  StereoInput input;
  // What the VFM sees when `input` holds a gray pair (the VFM takes RGB):
  // the views replicated to RGB. Empty: input.left_rgb / right_rgb.
  cv::Mat vfm_left_rgb;
  cv::Mat vfm_right_rgb;
  // Also compute mono maps for the response when the engine does not need
  // them (SGBM with mono outputs requested); ignored without a VFM.
  bool want_mono = false;
  absl::Time deadline = absl::InfiniteFuture();
  std::function<bool()> is_cancelled;
  // The network runs on the pair shrunk by this factor; 0 or 1 = full size.
  float inference_scale = 0;
  // Too large for the memory budget: run at the smallest scale that fits
  // instead of RESOURCE_EXHAUSTED.
  bool allow_downscale = false;
  // Its class and fair share in both pools.
  Flow flow;
};

struct MonoJob {
  cv::Mat image_rgb;
  absl::Time deadline = absl::InfiniteFuture();
  std::function<bool()> is_cancelled;
  Flow flow;
};

struct StereoJobResult {
  StereoOutput output;
  // Normalised mono maps used or produced (client's or VFM's); may be empty.
  cv::Mat mono_left;
  cv::Mat mono_right;
  double queue_ms = 0;  // both stages
  double vfm_ms = 0;
  double stereo_ms = 0;
  // The inference scale that ran (1 = full size).
  float inference_scale = 1;
  // The request's size, which the maps above are not at until
  // RestoreFullSize (output.disparity_low stays at the network's size).
  cv::Size full_size;
};

// Brings `result`'s maps to result->full_size with INTER_LINEAR, disparities
// and scaled mono maps times the inference scale; nothing to do at scale 1.
void RestoreFullSize(StereoJobResult* result);

struct MonoJobResult {
  cv::Mat mono;  // normalised to [0, 1] over this image
  float raw_min = 0;
  float raw_max = 0;
  double queue_ms = 0;
  double vfm_ms = 0;
};

// The engines a pipeline computes with; it owns them.
struct PipelineEngines {
  // Required.
  std::unique_ptr<StereoEngineFactory> stereo;
  // The stereo pipeline's monocular model; null: none loaded (clients send
  // mono maps, SubmitMono is refused).
  std::unique_ptr<MonoEngineFactory> vfm;
  // SubmitMono's model when it follows another convention than `vfm`'s (run
  // by the same VFM workers); null: `vfm` serves SubmitMono too.
  std::unique_ptr<MonoEngineFactory> estimate_mono;
};

// Runs on every worker before the pipeline takes jobs, so that no request
// pays for an engine's lazy initialisation (kernel and primitive selection,
// CUDA handles and streams), which is per worker, not per engine.
struct WarmUpOptions {
  // Pair sizes (width x height) each stereo and VFM worker computes once, on
  // random pairs (synthetic mono maps for a stereo engine that needs them),
  // at the inference scale a request of that size with allow_downscale runs
  // at. Empty: no warm-up.
  std::vector<cv::Size> sizes;
  // Refinement iterations of each stereo warm-up run: the second already
  // reuses everything the first set up.
  int iterations = 2;
};

struct PipelineOptions {
  WorkerPoolOptions stereo_pool{"stereo"};
  WorkerPoolOptions vfm_pool{"vfm"};
  // INVALID_ARGUMENT for a size below 1 x 1 or one that fits the memory
  // budget at no scale; a failing warm-up run fails Create with its error.
  WarmUpOptions warm_up;
  // Admission reads it, and both pools get it; null = RealClock::Get().
  const Clock* clock = nullptr;
  // Bytes the batches computing at once may take together (memory
  // admission, see above); <= 0: no memory admission.
  int64_t memory_budget_bytes = 0;
  // A budget shared with other pipelines (the versions of a model
  // repository), used instead of memory_budget_bytes; must outlive the
  // pipeline. Null: a budget of the pipeline's own.
  MemoryBudget* shared_memory = nullptr;
};

class DepthPipeline {
 public:
  // INVALID_ARGUMENT without a stereo engine or for bad pool or warm-up
  // options; an engine instance that cannot be created or warmed up fails it
  // with its error. Blocks until every worker is warm.
  // `observer` may be null; it must outlive the pipeline.
  static absl::StatusOr<std::unique_ptr<DepthPipeline>> Create(const PipelineOptions& options,
                                                               PipelineEngines engines,
                                                               PoolObserver* observer);
  ~DepthPipeline();

  absl::Status SubmitStereo(StereoJob job,
                            std::function<void(absl::StatusOr<StereoJobResult>)> done);
  absl::Status SubmitMono(MonoJob job, std::function<void(absl::StatusOr<MonoJobResult>)> done);

  // The inference scale SubmitStereo would run `job` at (a function of its
  // size and options alone), or the RESOURCE_EXHAUSTED it would return. A
  // stream compares it with its previous frame's before warm-starting.
  absl::StatusOr<double> InferenceScale(const StereoJob& job) const;

  // Finishes every accepted job, then stops the workers.
  void Shutdown();

  bool has_vfm() const { return vfm_pool_ != nullptr; }
  const StereoEngineFactory& stereo_engine() const { return *engines_.stereo; }
  // Null without a monocular model.
  const MonoEngineFactory* vfm_engine() const { return engines_.vfm.get(); }
  // EstimateMono's model: estimate_mono, else vfm; null without either.
  const MonoEngineFactory* estimate_mono_engine() const {
    return engines_.estimate_mono ? engines_.estimate_mono.get() : engines_.vfm.get();
  }
  // The budget (<= 0: none) and its current state, for server info and tests.
  int64_t memory_budget_bytes() const { return memory_.capacity(); }
  const MemoryBudget& memory() const { return memory_; }
  // The largest full-scale pair of this aspect (16:9 for server info) whose
  // stages fit the budget with `options`' vol_downsample and right view;
  // 0 x 0 without a budget.
  LargestFit LargestFullScale(int aspect_width, int aspect_height,
                              const StereoInput& options) const;

 private:
  struct VfmInput {
    std::vector<cv::Mat> images;  // one or two (a stereo pair) of one size
    bool estimate_mono = false;   // a SubmitMono image (its own batches)
  };
  using VfmOutput = std::vector<cv::Mat>;  // raw maps, one per image
  using StereoPool = WorkerPool<StereoInput, StereoOutput>;
  using VfmPool = WorkerPool<VfmInput, VfmOutput>;
  class StereoRunner;
  class VfmRunner;

  DepthPipeline(const Clock& clock, PipelineEngines engines, MemoryBudget* shared_memory,
                int64_t own_memory_bytes)
      : clock_(clock),
        engines_(std::move(engines)),
        own_memory_(own_memory_bytes),
        memory_(shared_memory ? *shared_memory : own_memory_) {}

  // Estimated bytes of each stage of a pair run at width x height.
  int64_t StereoBytes(int width, int height, const StereoInput& options) const;
  int64_t VfmBytes(int width, int height, int images) const;
  bool StagesFit(int width, int height, const StereoInput& options, bool runs_vfm) const;
  // The sizes the engines see for each warm-up size (downscaled where the
  // budget requires, as allow_downscale does), or INVALID_ARGUMENT.
  absl::StatusOr<std::vector<cv::Size>> WarmUpSizes(const WarmUpOptions& warm_up) const;
  // Whether the job's stereo stage waits for the VFM's maps.
  bool NeedsVfm(const StereoJob& job) const;
  // The scale the job runs at, or RESOURCE_EXHAUSTED.
  absl::StatusOr<double> ChooseScale(const StereoJob& job, bool runs_vfm) const;

  absl::Status SubmitStereoStage(StereoJob job, StereoJobResult partial,
                                 std::function<void(absl::StatusOr<StereoJobResult>)> done);

  const Clock& clock_;
  // The engines and the budget are declared before the pools, whose workers
  // use them, so that they outlive the workers.
  const PipelineEngines engines_;
  MemoryBudget own_memory_;
  MemoryBudget& memory_;
  std::unique_ptr<StereoPool> stereo_pool_;
  // Declared last so it is drained first: its callbacks feed the stereo pool.
  std::unique_ptr<VfmPool> vfm_pool_;
};

// Min-max normalisation to [0, 1] with one range over all `maps` (a stereo
// pair is normalised jointly). A constant input maps to zeros.
std::vector<cv::Mat> NormalizeJointly(const std::vector<cv::Mat>& maps, float* min_out = nullptr,
                                      float* max_out = nullptr);

// The size a W x H input runs at under inference scale s: round(W/s) x
// round(H/s), halves to even (Python's round, as the reference), at least 1.
cv::Size ScaledSize(cv::Size full, double scale);

// `map` (CV_32FC1) resized bilinearly to `size`, times `factor`.
cv::Mat ResizeMap(const cv::Mat& map, cv::Size size, double factor = 1);

}  // namespace depth::server

#endif  // DEPTH_SERVER_SCHEDULING_DEPTH_PIPELINE_H_
