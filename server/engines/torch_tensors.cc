#include "server/engines/torch_tensors.h"

#include <cstdint>
#include <cstring>
#include <stdexcept>
#include <string>

#include <ATen/Parallel.h>
#include <c10/core/impl/VirtualGuardImpl.h>
#include <torch/torch.h>

#include "absl/strings/str_cat.h"

namespace depth::server {
namespace {

// Host staging tensors: page-locked for a CUDA device, so that the upload is
// a DMA that does not block the worker.
torch::TensorOptions HostOptions(torch::ScalarType dtype, const torch::Device& device) {
  return torch::TensorOptions(dtype).pinned_memory(device.is_cuda());
}

torch::Tensor Upload(const torch::Tensor& host, const torch::Device& device) {
  return host.to(device, host.scalar_type(), /*non_blocking=*/device.is_cuda());
}

}  // namespace

torch::Tensor ImagesToTensor(absl::Span<const cv::Mat* const> images, const torch::Device& device) {
  const int h = images[0]->rows, w = images[0]->cols, type = images[0]->type();
  const bool wide = type == CV_16UC1;
  const int channels = images[0]->channels();
  torch::Tensor pixels =
      torch::empty({int64_t(images.size()), h, w, channels},
                   HostOptions(wide ? torch::kInt32 : torch::kUInt8, device));
  const size_t row_bytes = size_t(w) * images[0]->elemSize();
  for (size_t i = 0; i < images.size(); ++i) {
    const cv::Mat& image = *images[i];
    if (image.type() != type || image.rows != h || image.cols != w) {
      throw std::invalid_argument("ImagesToTensor: images of one batch differ in size or type");
    }
    for (int y = 0; y < h; ++y) {
      if (wide) {
        // LibTorch 1.13 has no uint16: widen on the host.
        const auto* row = image.ptr<uint16_t>(y);
        auto* out = pixels[int64_t(i)][y].data_ptr<int32_t>();
        for (int x = 0; x < w; ++x) out[x] = row[x];
      } else {
        std::memcpy(pixels[int64_t(i)][y].data_ptr(), image.ptr(y), row_bytes);
      }
    }
  }
  // Same arithmetic as the reference: float32(x) / 255 (16-bit: / 65535).
  return Upload(pixels, device)
      .permute({0, 3, 1, 2})
      .to(torch::kFloat32)
      .div(wide ? 65535.0 : 255.0)
      .contiguous();
}

torch::Tensor MapsToTensor(absl::Span<const cv::Mat* const> maps, const torch::Device& device) {
  const int h = maps[0]->rows, w = maps[0]->cols;
  torch::Tensor out =
      torch::empty({int64_t(maps.size()), 1, h, w}, HostOptions(torch::kFloat32, device));
  for (size_t i = 0; i < maps.size(); ++i) {
    for (int y = 0; y < h; ++y) {
      std::memcpy(out[int64_t(i)][0][y].data_ptr(), maps[i]->ptr(y), size_t(w) * sizeof(float));
    }
  }
  return Upload(out, device);
}

std::vector<std::vector<cv::Mat>> TensorsToMaps(absl::Span<const torch::Tensor> batches) {
  std::vector<torch::Tensor> rows;
  for (const torch::Tensor& batch : batches) {
    rows.push_back(batch.reshape({batch.size(0), -1}).to(torch::kFloat32));
  }
  const torch::Tensor packed = torch::cat(rows, 1);
  torch::Tensor host;
  if (packed.is_cuda()) {
    host = torch::empty(packed.sizes(), torch::TensorOptions(torch::kFloat32).pinned_memory(true));
    host.copy_(packed, /*non_blocking=*/true);
    WaitFor(c10::impl::VirtualGuardImpl(packed.device().type()).getStream(packed.device()));
  } else {
    host = packed.contiguous();
  }
  std::vector<std::vector<cv::Mat>> out(batches.size());
  int64_t offset = 0;
  for (size_t t = 0; t < batches.size(); ++t) {
    const int h = int(batches[t].size(-2)), w = int(batches[t].size(-1));
    for (int64_t b = 0; b < host.size(0); ++b) {
      cv::Mat map(h, w, CV_32F);
      std::memcpy(map.data, host[b].data_ptr<float>() + offset, map.total() * sizeof(float));
      out[t].push_back(std::move(map));
    }
    offset += int64_t(h) * w;
  }
  return out;
}

absl::StatusOr<torch::Device> TorchDeviceFor(const ComputeDevice& device) {
  if (!device.is_cuda()) return torch::Device(torch::kCPU);
  const std::string name = ComputeDeviceName(device);
  if (device.cuda_ordinal < ComputeDevice::kCurrentCuda) {
    return absl::InvalidArgumentError(
        absl::StrCat("--device: CUDA ordinal ", device.cuda_ordinal, " is negative"));
  }
  if (!torch::cuda::is_available()) {
    return absl::FailedPreconditionError(
        absl::StrCat("--device=", name, ": this LibTorch build sees no CUDA device"));
  }
  // Checked here: LibTorch's device index is narrower than int.
  const int64_t count = int64_t(torch::cuda::device_count());
  if (device.cuda_ordinal >= count) {
    return absl::FailedPreconditionError(
        absl::StrCat("--device=", name, ": this machine has ", count, " CUDA device(s)"));
  }
  return torch::Device(torch::kCUDA, torch::DeviceIndex(device.cuda_ordinal));
}

absl::Status CheckPrecisionRuns(model::Precision precision, const torch::Device& device) {
  try {
    model::CheckPrecisionSupported(precision, device);
    return absl::OkStatus();
  } catch (const model::PrecisionError& e) {
    return absl::InvalidArgumentError(absl::StrCat("--precision: ", e.what()));
  }
}

void SetTorchThreads(int threads) { at::set_num_threads(threads); }

std::optional<c10::Stream> WorkerStream(const torch::Device& device) {
  if (!device.is_cuda()) return std::nullopt;
  // Device-generic: compiles against CPU-only LibTorch builds too.
  return c10::impl::VirtualGuardImpl(device.type()).getStreamFromGlobalPool(device);
}

void WaitFor(const std::optional<c10::Stream>& stream) {
  if (stream) stream->synchronize();
}

}  // namespace depth::server
