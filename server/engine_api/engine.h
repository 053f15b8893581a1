// The compute seam of the server: a stereo engine turns batches of rectified
// pairs into disparity maps; a mono engine (the VFM) turns batches of images
// into relative inverse depth. The worker pools own engine instances, one per
// worker thread, so an instance is never called from two threads at once; the
// instances of one factory may share read-only state (network weights).
#ifndef DEPTH_SERVER_ENGINE_API_ENGINE_H_
#define DEPTH_SERVER_ENGINE_API_ENGINE_H_

#include <cstdint>
#include <functional>
#include <memory>
#include <optional>
#include <string>
#include <vector>

#include <opencv2/core/mat.hpp>

#include "absl/status/statusor.h"
#include "absl/time/time.h"
#include "absl/types/span.h"
#include "server/engine_api/compute_options.h"

namespace depth::server {

// What an engine reports of itself (ServerInfo, metrics labels): text, as
// the service prints it.
struct EngineIdentity {
  std::string engine;  // "sgbm", "stereoanywhere", "depth_anything_v2", ...
  std::string model;   // file name or configuration summary
  std::string device = "cpu";      // as LibTorch prints it: "cpu", "cuda", "cuda:N"
  std::string dtype = "float32";   // compute dtype: "float32", "bfloat16", "float16"
  std::string encoder;  // VFM encoder ("vits"...), "" otherwise
  // Depth Anything v2's pre- and post-processing: "stereo_anywhere" (the
  // stereo pipeline's VFM) or "upstream" (EstimateMono); "" otherwise.
  std::string convention;
};

// One rectified pair. Images are CV_8UC3 RGB of the same size, or both
// single-channel (CV_8UC1 or CV_16UC1) for a monochrome pair; mono maps are
// CV_32FC1 of that size in [0, 1], present only for engines that need them.
struct StereoInput {
  cv::Mat left_rgb;
  cv::Mat right_rgb;
  cv::Mat mono_left;
  cv::Mat mono_right;
  int iterations = 0;  // refinement iterations (neural engines)
  // Also compute the right view's disparity and the stereo confidence of the
  // final disparities (about twice the cost).
  bool want_right_view = false;
  // Disparity search range in pixels for engines with one (SGBM); 0 = the
  // engine's default. Neural engines search the whole row.
  int max_disparity = 0;
  // Neural engines: the mono volume aggregated at 1 / 2^vol_downsample of
  // the 1/4 resolution (less memory).
  int vol_downsample = 0;
  // Deadline-aware refinement (iterative engines): iterations stop once the
  // next one would not fit before `deadline`, but never below min_iterations.
  absl::Time deadline = absl::InfiniteFuture();
  int min_iterations = 0;
  // Temporal warm start (neural engines): a previous StereoOutput's
  // disparity_low to refine from instead of the scaled mono map; may be empty.
  cv::Mat initial_disparity_low;
};

// CV_32FC1 maps at the input size. Maps an engine does not produce are empty.
struct StereoOutput {
  cv::Mat disparity;     // left view, pixels, >= 0; 0 where unknown
  cv::Mat confidence;    // [0, 1]; 0 on holes (the neural engine's mono-guidance confidence)
  // With want_right_view: the right view's disparity, and the left-right
  // consistency of the final disparities in [0, 1] (left view).
  cv::Mat disparity_right;
  cv::Mat stereo_confidence;
  cv::Mat scaled_mono_left;
  cv::Mat scaled_mono_right;
  // The engine's own low-resolution state after refinement, to warm-start the
  // next frame of a stream; empty for engines without iterations.
  cv::Mat disparity_low;
  int iterations_run = 0;
  bool budget_cut = false;  // iterations_run < requested because of the deadline
};

class StereoEngine {
 public:
  virtual ~StereoEngine() = default;

  // Computes every pair of the batch; all pairs have the same size. The
  // result has one entry per input, in order; an error fails the whole batch
  // (INTERNAL for compute failures).
  virtual absl::StatusOr<std::vector<StereoOutput>> Run(
      absl::Span<const StereoInput* const> batch) = 0;
};

// Creates the per-worker engine instances of one configured engine.
class StereoEngineFactory {
 public:
  virtual ~StereoEngineFactory() = default;
  virtual absl::StatusOr<std::unique_ptr<StereoEngine>> CreateInstance() = 0;
  virtual EngineIdentity Identity() const = 0;
  // Where the instances compute (automatic batch sizes depend on it).
  virtual ComputeDevice Device() const { return ComputeDevice::Cpu(); }
  // True when inputs must carry mono maps (from the client or the VFM pool).
  virtual bool NeedsMono() const = 0;
  // Called once on each worker thread before its first batch (thread counts).
  virtual void InitWorkerThread(int threads_per_worker) const {}
  // Expected compute time of one batch of `batch` pairs of width x height
  // with the options of `options` (want_right_view, vol_downsample); empty
  // when unknown (not measured yet, or not an iterative engine).
  virtual std::optional<absl::Duration> EstimateCompute(int width, int height, int batch,
                                                        int iterations,
                                                        const StereoInput& options) const {
    return std::nullopt;
  }
  // Peak bytes one batch of `batch` pairs of width x height (the size the
  // engine runs at) needs above the idle process, with the options of
  // `options` (vol_downsample, want_right_view, max_disparity); linear in
  // batch. Empty when unknown: admission then reserves nothing for it. The
  // engines' formulas live in server/engines/memory_model.h.
  virtual std::optional<int64_t> EstimatePeakBytes(int width, int height, int batch,
                                                   const StereoInput& options) const {
    return std::nullopt;
  }
  // Device memory batches can still use now (read once the instances exist
  // and have warmed up): on CUDA the device's free memory plus the caching
  // allocator's cached, unallocated blocks. Empty on the CPU, whose limit is
  // the process's own (scheduling/process_limits.h).
  virtual std::optional<int64_t> DeviceMemoryForBatches() const { return std::nullopt; }
};

// A monocular model: CV_8UC3 RGB images of one size in, raw relative inverse
// depth (CV_32FC1, unnormalised, same size) out.
class MonoEngine {
 public:
  virtual ~MonoEngine() = default;
  virtual absl::StatusOr<std::vector<cv::Mat>> Run(
      absl::Span<const cv::Mat* const> images) = 0;
};

class MonoEngineFactory {
 public:
  virtual ~MonoEngineFactory() = default;
  virtual absl::StatusOr<std::unique_ptr<MonoEngine>> CreateInstance() = 0;
  virtual EngineIdentity Identity() const = 0;
  virtual void InitWorkerThread(int threads_per_worker) const {}
  // Peak bytes of one call on `images` images of width x height above the
  // idle process (linear in images); empty when unknown.
  virtual std::optional<int64_t> EstimatePeakBytes(int width, int height, int images) const {
    return std::nullopt;
  }
  // As StereoEngineFactory's.
  virtual std::optional<int64_t> DeviceMemoryForBatches() const { return std::nullopt; }
};

}  // namespace depth::server

#endif  // DEPTH_SERVER_ENGINE_API_ENGINE_H_
