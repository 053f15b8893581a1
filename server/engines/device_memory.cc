#include "server/engines/device_memory.h"

#include <algorithm>

#ifdef DEPTH_WITH_CUDA
#include <c10/cuda/CUDACachingAllocator.h>
#include <c10/cuda/CUDAFunctions.h>
#include <c10/cuda/CUDAGuard.h>
#include <cuda_runtime_api.h>
#endif

namespace depth::server {

std::optional<int64_t> DeviceMemoryForBatches(const ComputeDevice& device) {
  if (!device.is_cuda()) return std::nullopt;
#ifdef DEPTH_WITH_CUDA
  const int ordinal = device.cuda_ordinal == ComputeDevice::kCurrentCuda
                          ? int(c10::cuda::current_device())
                          : device.cuda_ordinal;
  c10::cuda::CUDAGuard guard(c10::DeviceIndex(ordinal));
  size_t free_bytes = 0, total_bytes = 0;
  if (cudaMemGetInfo(&free_bytes, &total_bytes) != cudaSuccess) {
    (void)cudaGetLastError();  // clears the error for the next call
    return std::nullopt;
  }
  const auto stats = c10::cuda::CUDACachingAllocator::getDeviceStats(ordinal);
  // Index 0 is StatType::AGGREGATE (all pools) in every LibTorch; the enum's
  // namespace moved in 2.x.
  const int64_t cached = stats.reserved_bytes[0].current - stats.allocated_bytes[0].current;
  return int64_t(free_bytes) + std::max<int64_t>(cached, 0);
#else
  return std::nullopt;
#endif
}

void ReleaseCachedDeviceMemory() {
#ifdef DEPTH_WITH_CUDA
  c10::cuda::CUDACachingAllocator::emptyCache();
#endif
}

}  // namespace depth::server
