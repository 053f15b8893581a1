// Where and how the native networks compute (ComputeOptions), as typed values
// (the precision is the model's own, model/precision_name.h), and their text
// forms: the --device and --precision flag values and the names printed for
// them. LibTorch-free, part of the engine seam; the neural
// engines map these onto LibTorch (server/engines/torch_tensors.h), and that
// is where a device the build or machine lacks is refused.
//
// Parsing never blocks; errors are INVALID_ARGUMENT naming the flag and the
// accepted values.
#ifndef DEPTH_SERVER_ENGINE_API_COMPUTE_OPTIONS_H_
#define DEPTH_SERVER_ENGINE_API_COMPUTE_OPTIONS_H_

#include <string>

#include "absl/status/statusor.h"
#include "absl/strings/string_view.h"
#include "model/precision_name.h"

namespace depth::server {

// A compute device: the CPU, or a CUDA device by ordinal.
struct ComputeDevice {
  enum class Kind { kCpu, kCuda };
  // The ordinal of "cuda" without one: the thread's current CUDA device
  // (device 0 unless the process selected another).
  static constexpr int kCurrentCuda = -1;

  static ComputeDevice Cpu() { return {}; }
  static ComputeDevice Cuda(int ordinal = kCurrentCuda) { return {Kind::kCuda, ordinal}; }
  bool is_cuda() const { return kind == Kind::kCuda; }

  Kind kind = Kind::kCpu;
  // CUDA only: "cuda:N" -> N (>= 0), "cuda" -> kCurrentCuda; kCurrentCuda
  // for the CPU.
  int cuda_ordinal = kCurrentCuda;
};
bool operator==(const ComputeDevice& a, const ComputeDevice& b);
inline bool operator!=(const ComputeDevice& a, const ComputeDevice& b) { return !(a == b); }

// Each default written once: the CPU at float32 (exact).
struct ComputeOptions {
  ComputeDevice device = ComputeDevice::Cpu();
  model::Precision precision = model::Precision::kFloat32;
};

// "cpu", "cuda" or "cuda:N" (N a decimal ordinal >= 0); INVALID_ARGUMENT
// naming --device otherwise.
absl::StatusOr<ComputeDevice> ParseComputeDevice(absl::string_view text);
// The text ParseComputeDevice reads back: "cpu", "cuda", "cuda:N".
std::string ComputeDeviceName(const ComputeDevice& device);

// "fp32", "bf16" or "fp16" (model::PrecisionName prints them);
// INVALID_ARGUMENT naming --precision otherwise.
absl::StatusOr<model::Precision> ParseComputePrecision(absl::string_view text);

// Abseil flag support (found by argument-dependent lookup): ABSL_FLAG of these
// types parses with the functions above, and a bad value stops the program at
// flag parsing with their message.
bool AbslParseFlag(absl::string_view text, ComputeDevice* device, std::string* error);
std::string AbslUnparseFlag(const ComputeDevice& device);

}  // namespace depth::server

// In the precision's own namespace, where argument-dependent lookup finds it.
namespace depth::model {
bool AbslParseFlag(absl::string_view text, Precision* precision, std::string* error);
std::string AbslUnparseFlag(Precision precision);
}  // namespace depth::model

#endif  // DEPTH_SERVER_ENGINE_API_COMPUTE_OPTIONS_H_
