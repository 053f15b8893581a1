// LibTorch engines fail a device allocation by throwing c10::OutOfMemoryError
// (CUDA's caching allocator; memory admission's estimates count host RAM and
// can miss the device's real state). The pool would report that as INTERNAL
// and the allocator would keep its cached blocks. These wrappers make it
// RESOURCE_EXHAUSTED for that batch alone, naming its size and the estimate
// admission used, after the allocator's unused cached blocks go back to the
// device, so the next batch (a smaller one, or the same once others finished)
// can allocate and the server keeps serving. Other errors pass unchanged.
//
// Each wrapper owns the factory it wraps; instances own theirs.
#ifndef DEPTH_SERVER_ENGINES_DEVICE_MEMORY_GUARD_H_
#define DEPTH_SERVER_ENGINES_DEVICE_MEMORY_GUARD_H_

#include <memory>

#include "server/engine_api/engine.h"

namespace depth::server {

std::unique_ptr<StereoEngineFactory> GuardDeviceMemory(
    std::unique_ptr<StereoEngineFactory> factory);
std::unique_ptr<MonoEngineFactory> GuardDeviceMemory(std::unique_ptr<MonoEngineFactory> factory);

}  // namespace depth::server

#endif  // DEPTH_SERVER_ENGINES_DEVICE_MEMORY_GUARD_H_
