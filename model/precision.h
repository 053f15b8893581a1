// Compute precision of the native networks (precision_name.h): fp32 (exact
// to the reference) or autocast to a 16-bit float type, as torch.autocast
// does in the reference's --mixed_precision mode.
#ifndef DEPTH_MODEL_PRECISION_H_
#define DEPTH_MODEL_PRECISION_H_

#include <stdexcept>
#include <string>

#include <c10/core/Device.h>
#include <c10/core/ScalarType.h>

#include "model/precision_name.h"

namespace depth::model {

class PrecisionError : public std::invalid_argument {
 public:
  using std::invalid_argument::invalid_argument;
};

// "fp32", "bf16" or "fp16"; throws PrecisionError for anything else.
Precision ParsePrecision(const std::string& name);
// The dtype autocast lowers to (kFloat for fp32), and its name as the
// service reports it ("float32", "bfloat16", "float16").
c10::ScalarType ComputeDtype(Precision precision);
std::string ComputeDtypeName(Precision precision);
// Throws PrecisionError when `device` cannot run `precision` (fp16 off CUDA).
void CheckPrecisionSupported(Precision precision, const c10::Device& device);
// What this thread's convolutions on `device` compute in now: autocast's
// 16-bit type inside a 16-bit AutocastScope, else kFloat.
c10::ScalarType ProductDtype(const c10::Device& device);

// Runs this thread's operations on `device`'s type at `precision` while alive:
// autocast to its 16-bit type, or autocast off for fp32 (so a scope can keep
// a step of a 16-bit run exact). fp32 also turns TF32 off for the process:
// LibTorch runs fp32 cuDNN convolutions in TF32 by default on recent GPUs,
// about 1e-3 off the reference; 16-bit precisions leave the flags alone. The previous state comes back afterwards;
// leaving the outermost autocast drops the 16-bit weight copies it cached.
// Not movable: one per scope.
class AutocastScope {
 public:
  AutocastScope(Precision precision, const c10::Device& device);
  ~AutocastScope();
  AutocastScope(const AutocastScope&) = delete;
  AutocastScope& operator=(const AutocastScope&) = delete;

 private:
  bool cuda_;
  bool was_enabled_;
  c10::ScalarType previous_dtype_;
};

}  // namespace depth::model

#endif  // DEPTH_MODEL_PRECISION_H_
