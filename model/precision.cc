#include "model/precision.h"

#include <ATen/Context.h>
#include <ATen/autocast_mode.h>
#include <torch/version.h>

namespace depth::model {
namespace {

// LibTorch 2.4 replaced the per-device autocast setters with device-typed
// ones; 1.13 (Debian) has only the old ones.
#if TORCH_VERSION_MAJOR >= 3 || (TORCH_VERSION_MAJOR == 2 && TORCH_VERSION_MINOR >= 4)
bool AutocastEnabled(bool cuda) {
  return at::autocast::is_autocast_enabled(cuda ? at::kCUDA : at::kCPU);
}
c10::ScalarType AutocastDtype(bool cuda) {
  return at::autocast::get_autocast_dtype(cuda ? at::kCUDA : at::kCPU);
}
void SetAutocast(bool cuda, bool enabled, c10::ScalarType dtype) {
  at::autocast::set_autocast_enabled(cuda ? at::kCUDA : at::kCPU, enabled);
  at::autocast::set_autocast_dtype(cuda ? at::kCUDA : at::kCPU, dtype);
}
#else
bool AutocastEnabled(bool cuda) {
  return cuda ? at::autocast::is_enabled() : at::autocast::is_cpu_enabled();
}
c10::ScalarType AutocastDtype(bool cuda) {
  return cuda ? at::autocast::get_autocast_gpu_dtype()
              : at::autocast::get_autocast_cpu_dtype();
}
void SetAutocast(bool cuda, bool enabled, c10::ScalarType dtype) {
  if (cuda) {
    at::autocast::set_enabled(enabled);
    at::autocast::set_autocast_gpu_dtype(dtype);
  } else {
    at::autocast::set_cpu_enabled(enabled);
    at::autocast::set_autocast_cpu_dtype(dtype);
  }
}
#endif

}  // namespace

Precision ParsePrecision(const std::string& name) {
  if (const std::optional<Precision> precision = PrecisionNamed(name)) return *precision;
  throw PrecisionError("unknown precision '" + name + "' (expected fp32, bf16 or fp16)");
}

c10::ScalarType ComputeDtype(Precision precision) {
  switch (precision) {
    case Precision::kBFloat16: return c10::ScalarType::BFloat16;
    case Precision::kFloat16: return c10::ScalarType::Half;
    case Precision::kFloat32: break;
  }
  return c10::ScalarType::Float;
}

std::string ComputeDtypeName(Precision precision) {
  switch (precision) {
    case Precision::kBFloat16: return "bfloat16";
    case Precision::kFloat16: return "float16";
    case Precision::kFloat32: break;
  }
  return "float32";
}

void CheckPrecisionSupported(Precision precision, const c10::Device& device) {
  if (precision == Precision::kFloat16 && !device.is_cuda()) {
    throw PrecisionError("fp16 precision needs a CUDA device (CPU autocast has no fp16); device is " +
                         device.str());
  }
  if (precision != Precision::kFloat32 && !device.is_cpu() && !device.is_cuda()) {
    throw PrecisionError(PrecisionName(precision) + " precision runs on cpu or cuda; device is " +
                         device.str());
  }
}

c10::ScalarType ProductDtype(const c10::Device& device) {
  return AutocastEnabled(device.is_cuda()) ? AutocastDtype(device.is_cuda()) : c10::kFloat;
}

AutocastScope::AutocastScope(Precision precision, const c10::Device& device)
    : cuda_(device.is_cuda()),
      was_enabled_(AutocastEnabled(cuda_)),
      previous_dtype_(AutocastDtype(cuda_)) {
  CheckPrecisionSupported(precision, device);
  const bool enable = precision != Precision::kFloat32;
  if (!enable) {
    at::globalContext().setAllowTF32CuDNN(false);
    at::globalContext().setAllowTF32CuBLAS(false);
  }
  SetAutocast(cuda_, enable, enable ? ComputeDtype(precision) : previous_dtype_);
}

AutocastScope::~AutocastScope() {
  if (!was_enabled_) at::autocast::clear_cache();
  SetAutocast(cuda_, was_enabled_, previous_dtype_);
}

}  // namespace depth::model
