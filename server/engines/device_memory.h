// What a CUDA device's memory holds for batches, read from LibTorch's caching
// allocator and the driver. Both functions do nothing on the CPU and in a
// LibTorch built without CUDA. Thread-safe; they synchronise nothing.
#ifndef DEPTH_SERVER_ENGINES_DEVICE_MEMORY_H_
#define DEPTH_SERVER_ENGINES_DEVICE_MEMORY_H_

#include <cstdint>
#include <optional>

#include "server/engine_api/compute_options.h"

namespace depth::server {

// The device's free memory plus the caching allocator's reserved but
// unallocated blocks (what warm-up left cached, every worker's stream pool
// included: the allocator frees them when an allocation needs the room).
// Empty on the CPU, or when the driver cannot tell.
std::optional<int64_t> DeviceMemoryForBatches(const ComputeDevice& device);

// Gives the caching allocator's unused blocks back to the device.
void ReleaseCachedDeviceMemory();

}  // namespace depth::server

#endif  // DEPTH_SERVER_ENGINES_DEVICE_MEMORY_H_
