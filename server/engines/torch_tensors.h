// Conversions between OpenCV images/maps and LibTorch tensors for the neural
// engines, plus the thread, device and stream set-up they share: the one place
// the typed compute options become LibTorch's device and the model's precision.
#ifndef DEPTH_SERVER_ENGINES_TORCH_TENSORS_H_
#define DEPTH_SERVER_ENGINES_TORCH_TENSORS_H_

#include <optional>
#include <vector>

#include <c10/core/Stream.h>
#include <c10/core/StreamGuard.h>
#include <opencv2/core/mat.hpp>
#include <torch/types.h>

#include "absl/status/statusor.h"
#include "absl/types/span.h"
#include "model/precision.h"
#include "server/engine_api/compute_options.h"

namespace depth::server {

// Images of one size and one type -> B x C x H x W float in [0, 1]: CV_8UC3
// RGB (C = 3, x / 255), or CV_8UC1 / CV_16UC1 gray (C = 1, x / 255 or
// x / 65535). For a CUDA device the bytes go through pinned host memory,
// copied asynchronously on the current stream (as MapsToTensor).
torch::Tensor ImagesToTensor(absl::Span<const cv::Mat* const> images, const torch::Device& device);

// CV_32FC1 maps of one size -> B x 1 x H x W float.
torch::Tensor MapsToTensor(absl::Span<const cv::Mat* const> maps, const torch::Device& device);

// Each B x [1 x] H x W tensor (any float type; sizes may differ between
// tensors) -> its B CV_32FC1 maps: out[tensor][row]. All come back in one
// device-to-host copy (through pinned memory on a CUDA device, on the
// current stream), not one per map.
std::vector<std::vector<cv::Mat>> TensorsToMaps(absl::Span<const torch::Tensor> batches);

// The LibTorch device of `device`: FAILED_PRECONDITION naming --device when
// this LibTorch build or machine has no such CUDA device.
absl::StatusOr<torch::Device> TorchDeviceFor(const ComputeDevice& device);

// INVALID_ARGUMENT naming --precision when `device` cannot run `precision`
// (fp16 off CUDA).
absl::Status CheckPrecisionRuns(model::Precision precision, const torch::Device& device);

// Intra-op threads for the calling worker thread.
void SetTorchThreads(int threads);

// A CUDA stream of its own from LibTorch's pool, for one engine instance (one
// per worker): workers' kernels and copies then overlap instead of queuing on
// the default stream. nullopt on the CPU.
std::optional<c10::Stream> WorkerStream(const torch::Device& device);

// Blocks until the work queued on `stream` is done; nothing for nullopt.
void WaitFor(const std::optional<c10::Stream>& stream);

// Makes `stream`, if any, this thread's current stream on its device while
// alive.
class OnStream {
 public:
  explicit OnStream(const std::optional<c10::Stream>& stream) {
    if (stream) guard_.emplace(*stream);
  }

 private:
  std::optional<c10::StreamGuard> guard_;
};

}  // namespace depth::server

#endif  // DEPTH_SERVER_ENGINES_TORCH_TENSORS_H_
