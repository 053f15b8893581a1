// Small constant tensors that depend on a shape alone (resize taps,
// normalisation constants, correlation offsets), made once per device and
// kept. On CUDA each one made per call is an upload from pageable memory,
// which blocks the host until the worker's stream has caught up; kept, a
// call uploads nothing.
//
// At most kMaxDeviceConstants are kept; past that they are made per call
// again. Nothing is ever evicted: a tensor still read by a kernel queued on
// another worker's stream must not be freed and reused under it.
// Thread-safe; `make` runs outside the lock (two first callers may both make
// one, the first kept wins).
#ifndef DEPTH_MODEL_DEVICE_CONSTANTS_H_
#define DEPTH_MODEL_DEVICE_CONSTANTS_H_

#include <cstddef>
#include <functional>
#include <string>

#include <ATen/core/Tensor.h>
#include <c10/core/Device.h>

namespace depth::model {

inline constexpr size_t kMaxDeviceConstants = 1024;

// The tensor kept for `key` on `device`, else `make()` (on any device: the
// result is moved to `device`), kept when there is room. Callers must not
// write to it.
at::Tensor DeviceConstant(const std::string& key, const c10::Device& device,
                          const std::function<at::Tensor()>& make);

// How many are kept (tests).
size_t DeviceConstantCount();

}  // namespace depth::model

#endif  // DEPTH_MODEL_DEVICE_CONSTANTS_H_
